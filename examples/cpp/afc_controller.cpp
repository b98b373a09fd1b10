#include "afc_controller.hpp"

#include <cmath>
#include <utility>

namespace afc_ros2_control {

namespace {

// The state interfaces, in the order state_interface_configuration() names them.
constexpr std::size_t kPosition = 0;
constexpr std::size_t kVelocity = 3;
constexpr std::size_t kBrake = 6;
constexpr std::size_t kWristPosition = 9;
constexpr std::size_t kWristVelocity = 12;
constexpr std::size_t kStateInterfaces = 15;

const char *const kAxes[3] = {"x", "y", "z"};

}  // namespace

AfcController::~AfcController() { afc_controller_free(controller_); }

InterfaceConfiguration AfcController::state_interface_configuration() const {
    InterfaceConfiguration config;
    for (const char *kind : {"position", "velocity", "brake"}) {
        for (int j = 1; j <= AFC_JOINTS; ++j) config.names.push_back("joint" + std::to_string(j) + "/" + kind);
    }
    for (const char *kind : {"position", "velocity"}) {
        for (const char *axis : kAxes) config.names.push_back(std::string("wrist_center/") + axis + "/" + kind);
    }
    return config;
}

InterfaceConfiguration AfcController::command_interface_configuration() const {
    InterfaceConfiguration config;
    for (int j = 1; j <= AFC_JOINTS; ++j) config.names.push_back("joint" + std::to_string(j) + "/effort");
    return config;
}

InterfaceConfiguration AfcController::reference_interface_configuration() const {
    InterfaceConfiguration config;
    for (const char *kind : {"position", "velocity", "acceleration"}) {
        for (const char *axis : kAxes) config.names.push_back(std::string("wrist_center/") + axis + "/" + kind);
    }
    return config;
}

CallbackReturn AfcController::fail(const char *message) {
    error_ = message;
    return CallbackReturn::FAILURE;
}

CallbackReturn AfcController::on_configure() {
    afc_status status = afc_config_preset(params_.preset, &config_);
    if (status != AFC_STATUS_OK) return fail(afc_last_error());
    config_.reading = params_.reading == Reading::Model ? AFC_READING_MODEL : AFC_READING_SENSOR;
    if (!(params_.update_rate_hz > 0.0)) return fail("update_rate_hz must be positive");
    config_.period_s = 1.0 / params_.update_rate_hz;
    // The parameters are checked before anything is made; the message names the field.
    if ((status = afc_config_validate(&config_)) != AFC_STATUS_OK) return fail(afc_last_error());
    afc_controller_free(controller_);
    controller_ = nullptr;
    if ((status = afc_controller_new(&config_, &controller_)) != AFC_STATUS_OK) {
        return fail(afc_last_error());
    }
    has_learned_ = false;
    return CallbackReturn::SUCCESS;
}

void AfcController::assign_interfaces(std::vector<LoanedStateInterface> state,
                                      std::vector<LoanedCommandInterface> command) {
    state_ = std::move(state);
    command_ = std::move(command);
}

CallbackReturn AfcController::on_activate() {
    if (controller_ == nullptr) return fail("on_activate before on_configure");
    if (state_.size() != kStateInterfaces || command_.size() != AFC_JOINTS) {
        return fail("the loaned interfaces are not the ones configured");
    }
    // Hold the pose the arm is in: the wrist centre the controller regulates, measured under
    // the sensor reading, through its own model from the joints under the model reading.
    if (params_.reading == Reading::Sensor) {
        for (std::size_t i = 0; i < 3; ++i) hold_pose_[i] = state_[kWristPosition + i].get_value();
    } else {
        double q[3];
        for (std::size_t i = 0; i < 3; ++i) q[i] = state_[kPosition + i].get_value();
        double x[3];
        afc_status status = afc_model_forward(controller_, &q, &x);
        if (status != AFC_STATUS_OK) return fail(afc_last_error());
        for (std::size_t i = 0; i < 3; ++i) hold_pose_[i] = x[i];
    }
    reference_.fill(NAN);
    // A re-activation goes on from what the controller had learned.
    if (has_learned_) {
        afc_status status = afc_restore(controller_, &learned_);
        if (status != AFC_STATUS_OK) return fail(afc_last_error());
    }
    first_update_ = true;
    return CallbackReturn::SUCCESS;
}

CallbackReturn AfcController::on_deactivate() {
    if (controller_ == nullptr) return CallbackReturn::SUCCESS;
    afc_status status = afc_snapshot_take(controller_, &learned_);
    if (status != AFC_STATUS_OK) return fail(afc_last_error());
    has_learned_ = true;
    return CallbackReturn::SUCCESS;
}

return_type AfcController::update(const Time &time, const Duration &period) {
    (void)time;  // the controller's law is time-invariant: the reference carries the time
    if (controller_ == nullptr) {
        error_ = "update before on_configure";
        return return_type::ERROR;
    }
    afc_input input{};
    // The measured period; the nominal one at the first update after activation, when there
    // is no previous update to measure from.
    input.dt_s = first_update_ || !(period.seconds() > 0.0) ? config_.period_s : period.seconds();
    first_update_ = false;
    // The reference from upstream, or the activation pose while there is none.
    const bool referenced = !std::isnan(reference_[0]) && !std::isnan(reference_[1]) && !std::isnan(reference_[2]);
    for (std::size_t i = 0; i < 3; ++i) {
        input.ref_pos[i] = referenced ? reference_[i] : hold_pose_[i];
        input.ref_vel[i] = referenced && !std::isnan(reference_[3 + i]) ? reference_[3 + i] : 0.0;
        input.ref_acc[i] = referenced && !std::isnan(reference_[6 + i]) ? reference_[6 + i] : 0.0;
        input.q[i] = state_[kPosition + i].get_value();
        input.qd[i] = state_[kVelocity + i].get_value();
        input.x[i] = state_[kWristPosition + i].get_value();
        input.xd[i] = state_[kWristVelocity + i].get_value();
        // A braked joint is not moved by its effort: its adaptation is held.
        if (state_[kBrake + i].get_value() > 0.5) input.hold_adaptation |= 1u << i;
    }
    afc_status status = afc_step(controller_, &input, &output_);
    if (status != AFC_STATUS_OK) {
        error_ = afc_last_error();
        return return_type::ERROR;
    }
    // A non-finite or stale input is not an error: afc_step held the last effort and flagged it.
    for (std::size_t i = 0; i < 3; ++i) command_[i].set_value(output_.effort[i]);
    return return_type::OK;
}

}  // namespace afc_ros2_control
