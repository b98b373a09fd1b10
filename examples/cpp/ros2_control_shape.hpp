// The few ros2_control types the example's controller is written against, reduced to what it
// uses, so that the example builds with no ROS installation. Each has the name and the meaning
// of its ros2_control counterpart (README, "A ros2_control controller"):
//
//   CallbackReturn        rclcpp_lifecycle::node_interfaces::LifecycleNodeInterface::CallbackReturn
//   return_type           controller_interface::return_type
//   Time, Duration        rclcpp::Time, rclcpp::Duration (only seconds())
//   LoanedStateInterface  hardware_interface::LoanedStateInterface (get_value())
//   LoanedCommandInterface hardware_interface::LoanedCommandInterface (set_value())
//   InterfaceConfiguration controller_interface::InterfaceConfiguration (INDIVIDUAL names)
#pragma once

#include <string>
#include <utility>
#include <vector>

namespace ros2_control_shape {

enum class CallbackReturn { SUCCESS, FAILURE, ERROR };
enum class return_type { OK, ERROR };

class Time {
  public:
    explicit Time(double seconds) : seconds_(seconds) {}
    double seconds() const { return seconds_; }

  private:
    double seconds_;
};

class Duration {
  public:
    explicit Duration(double seconds) : seconds_(seconds) {}
    double seconds() const { return seconds_; }

  private:
    double seconds_;
};

// A state interface the controller manager lends: a value the hardware's read() wrote.
class LoanedStateInterface {
  public:
    LoanedStateInterface(std::string name, const double *value) : name_(std::move(name)), value_(value) {}
    const std::string &get_name() const { return name_; }
    double get_value() const { return *value_; }

  private:
    std::string name_;
    const double *value_;
};

// A command interface the controller manager lends: a value the hardware's write() reads.
class LoanedCommandInterface {
  public:
    LoanedCommandInterface(std::string name, double *value) : name_(std::move(name)), value_(value) {}
    const std::string &get_name() const { return name_; }
    void set_value(double value) { *value_ = value; }

  private:
    std::string name_;
    double *value_;
};

// The interfaces a controller claims, by name, in the order it will index them.
struct InterfaceConfiguration {
    std::vector<std::string> names;
};

}  // namespace ros2_control_shape
