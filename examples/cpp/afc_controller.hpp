// The afc controller as a ros2_control controller: the lifecycle and the real-time update()
// of controller_interface::ChainableControllerInterface, over libafc's C API.
//
// Interfaces (claimed by name, in this order):
//   state:     joint1..3/position, joint1..3/velocity (rad, rad/s), joint1..3/brake (1 engaged),
//              wrist_center/x|y|z/position, wrist_center/x|y|z/velocity (m, m/s; the sensor)
//   command:   joint1..3/effort (the drive's unit: V, or N m for torque drives)
//   reference: wrist_center/x|y|z/position|velocity|acceleration, exported to an upstream
//              controller (a trajectory); NaN, the value before anyone writes them, holds the
//              pose the arm had at activation.
#pragma once

#include "ros2_control_shape.hpp"

#include <afc.h>

#include <array>
#include <string>
#include <vector>

namespace afc_ros2_control {

using namespace ros2_control_shape;

// How the controller measures the wrist centre (AFC_READING_*).
enum class Reading { Sensor, Model };

class AfcController {
  public:
    // The parameters a controller's node would declare.
    struct Params {
        uint32_t preset = AFC_PRESET_D;  // the paper's gains and law
        Reading reading = Reading::Sensor;
        double update_rate_hz = 1000.0;  // the controller manager's rate
    };

    explicit AfcController(Params params) : params_(params) {}
    ~AfcController();
    AfcController(const AfcController &) = delete;
    AfcController &operator=(const AfcController &) = delete;

    InterfaceConfiguration state_interface_configuration() const;
    InterfaceConfiguration command_interface_configuration() const;
    InterfaceConfiguration reference_interface_configuration() const;

    // Off the real-time thread; may allocate and fail.
    CallbackReturn on_configure();
    // The loaned interfaces are assigned (in configuration order) before on_activate.
    void assign_interfaces(std::vector<LoanedStateInterface> state, std::vector<LoanedCommandInterface> command);
    // The upstream controller writes these (in reference_interface_configuration()'s order).
    double *reference_interfaces() { return reference_.data(); }
    CallbackReturn on_activate();
    CallbackReturn on_deactivate();

    // The real-time path: no allocation, no lock, no system call.
    return_type update(const Time &time, const Duration &period);

    // What the last update did (flags, the effort, the model's factors), for the host's log.
    const afc_output &last_output() const { return output_; }
    // The message of the last failure: libafc's afc_last_error() of the failing call, or the
    // controller's own; a static or thread-local string, so that update() can fail without
    // allocating.
    const char *error() const { return error_; }

  private:
    CallbackReturn fail(const char *message);

    Params params_;
    afc_config config_{};
    afc_controller *controller_ = nullptr;
    std::vector<LoanedStateInterface> state_;
    std::vector<LoanedCommandInterface> command_;
    std::array<double, 9> reference_{};
    std::array<double, 3> hold_pose_{};
    afc_output output_{};
    afc_snapshot learned_{};
    bool has_learned_ = false;
    bool first_update_ = true;
    const char *error_ = "";
};

}  // namespace afc_ros2_control
