// A controller manager in miniature around the ros2_control-shaped afc controller: the
// PUMA 560 emulator as the hardware (read() and write() over libafc's afc_plant_*), an
// upstream "trajectory controller" writing scenario D's circle into the controller's
// reference interfaces (afc_reference_eval), and the lifecycle configure, activate, update at
// 1 kHz, deactivate. The time is the emulator's (simulated, as fast as it computes); a real
// controller manager sleeps to its period.
//
//   afc_ros2_control_example [--seconds S] [--hold S] [--reading sensor|model]
//
// stdout: one JSON line, the true task error as `puma-sim run D` reports it in summary.json
// (rms, max, max over the last 2 s): with --hold 0 (the default) and the sensor reading, equal
// to the simulator's to the last bit. With --hold S the upstream controller starts the circle
// S seconds after activation; until then the controller holds the activation pose, and
// hold_drift_m is how far the wrist centre moved meanwhile.
// stderr: the time of each update() (p50, p99, max), measured here.
#include "afc_controller.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <string>
#include <vector>

using namespace afc_ros2_control;

namespace {

// The emulator as a ros2_control hardware component: named interfaces over afc_plant.
class EmulatedPuma {
  public:
    EmulatedPuma() {
        const char *axes[3] = {"x", "y", "z"};
        for (int j = 0; j < AFC_JOINTS; ++j) {
            const std::string joint = "joint" + std::to_string(j + 1);
            state_by_name_[joint + "/position"] = &position_[j];
            state_by_name_[joint + "/velocity"] = &velocity_[j];
            state_by_name_[joint + "/brake"] = &brake_[j];
            command_by_name_[joint + "/effort"] = &effort_[j];
            state_by_name_[std::string("wrist_center/") + axes[j] + "/position"] = &wrist_position_[j];
            state_by_name_[std::string("wrist_center/") + axes[j] + "/velocity"] = &wrist_velocity_[j];
        }
    }
    ~EmulatedPuma() { afc_plant_free(plant_); }
    EmulatedPuma(const EmulatedPuma &) = delete;
    EmulatedPuma &operator=(const EmulatedPuma &) = delete;

    bool configure(const char *scenario) {
        return afc_plant_from_scenario(scenario, &plant_) == AFC_STATUS_OK &&
               afc_plant_sample(plant_, &sample_) == AFC_STATUS_OK;
    }

    // Lends the interfaces a controller claims; false, naming it, if one does not exist.
    bool loan_state(const InterfaceConfiguration &config, std::vector<LoanedStateInterface> &out) {
        for (const std::string &name : config.names) {
            auto found = state_by_name_.find(name);
            if (found == state_by_name_.end()) return missing(name);
            out.emplace_back(name, found->second);
        }
        return true;
    }
    bool loan_command(const InterfaceConfiguration &config, std::vector<LoanedCommandInterface> &out) {
        for (const std::string &name : config.names) {
            auto found = command_by_name_.find(name);
            if (found == command_by_name_.end()) return missing(name);
            out.emplace_back(name, found->second);
        }
        return true;
    }

    // The drives' sample into the state interfaces: what the sensors report.
    void read() {
        for (int j = 0; j < AFC_JOINTS; ++j) {
            position_[j] = sample_.q_measured[j];
            velocity_[j] = sample_.qd[j];
            brake_[j] = (sample_.braked >> j) & 1u ? 1.0 : 0.0;
            wrist_position_[j] = sample_.x_measured[j];
            wrist_velocity_[j] = sample_.xd[j];
        }
    }

    // The effort commands to the drives, held over one period.
    bool write() { return afc_plant_tick(plant_, effort_, &sample_) == AFC_STATUS_OK; }

    bool brake_all() { return afc_plant_set_brake(plant_, AFC_HOLD_ALL) == AFC_STATUS_OK; }
    const afc_plant_state &sample() const { return sample_; }

  private:
    static bool missing(const std::string &name) {
        std::fprintf(stderr, "afc_ros2_control_example: the hardware has no interface '%s'\n", name.c_str());
        return false;
    }

    afc_plant *plant_ = nullptr;
    afc_plant_state sample_{};
    double position_[3] = {NAN, NAN, NAN}, velocity_[3] = {NAN, NAN, NAN}, brake_[3] = {0, 0, 0};
    double wrist_position_[3] = {NAN, NAN, NAN}, wrist_velocity_[3] = {NAN, NAN, NAN};
    double effort_[3] = {0, 0, 0};
    std::map<std::string, double *> state_by_name_;
    std::map<std::string, double *> command_by_name_;
};

int usage(const char *problem) {
    if (problem != nullptr) std::fprintf(stderr, "afc_ros2_control_example: %s\n", problem);
    std::fprintf(stderr,
                 "usage: afc_ros2_control_example [--seconds S (0 to 3600, default 10)] [--hold S (default 0)]\n"
                 "                                [--reading sensor|model (default sensor)]\n");
    return problem != nullptr ? 2 : 0;
}

bool parse_seconds(const char *text, double &out) {
    char *end = nullptr;
    out = std::strtod(text, &end);
    return end != text && *end == '\0' && std::isfinite(out) && out >= 0.0 && out <= 3600.0;
}

}  // namespace

int main(int argc, char **argv) {
    double seconds = 10.0, hold_s = 0.0;
    Reading reading = Reading::Sensor;
    for (int i = 1; i < argc; ++i) {
        const std::string arg = argv[i];
        const char *value = i + 1 < argc ? argv[i + 1] : nullptr;
        if (arg == "--help" || arg == "-h") return usage(nullptr);
        if (value == nullptr) return usage(("'" + arg + "' needs a value, or is unknown").c_str());
        ++i;
        if (arg == "--seconds") {
            if (!parse_seconds(value, seconds) || seconds == 0.0) return usage("--seconds takes a number in (0, 3600]");
        } else if (arg == "--hold") {
            if (!parse_seconds(value, hold_s)) return usage("--hold takes a number in [0, 3600]");
        } else if (arg == "--reading") {
            if (std::strcmp(value, "sensor") == 0) {
                reading = Reading::Sensor;
            } else if (std::strcmp(value, "model") == 0) {
                reading = Reading::Model;
            } else {
                return usage("--reading is sensor or model");
            }
        } else {
            return usage(("unknown argument '" + arg + "'").c_str());
        }
    }
    if (!(hold_s < seconds)) return usage("--hold must be shorter than --seconds");

    // The hardware, then the controller: configure, loan the interfaces, activate.
    EmulatedPuma hardware;
    if (!hardware.configure(afc_builtin_scenario("D"))) {
        std::fprintf(stderr, "afc_ros2_control_example: the emulator: %s\n", afc_last_error());
        return 1;
    }
    AfcController::Params params;
    params.reading = reading;
    AfcController controller(params);
    if (controller.on_configure() != CallbackReturn::SUCCESS) {
        std::fprintf(stderr, "afc_ros2_control_example: on_configure: %s\n", controller.error());
        return 1;
    }
    std::vector<LoanedStateInterface> state;
    std::vector<LoanedCommandInterface> command;
    if (!hardware.loan_state(controller.state_interface_configuration(), state) ||
        !hardware.loan_command(controller.command_interface_configuration(), command)) {
        return 1;
    }
    controller.assign_interfaces(std::move(state), std::move(command));
    hardware.read();
    if (controller.on_activate() != CallbackReturn::SUCCESS) {
        std::fprintf(stderr, "afc_ros2_control_example: on_activate: %s\n", controller.error());
        return 1;
    }

    // The upstream controller: scenario D's circle, from the end of the hold.
    afc_reference trajectory;
    if (afc_reference_preset(AFC_PRESET_D, &trajectory) != AFC_STATUS_OK) {
        std::fprintf(stderr, "afc_ros2_control_example: the reference: %s\n", afc_last_error());
        return 1;
    }
    const double period_s = 1.0 / params.update_rate_hz;
    const long steps = std::lround(seconds / period_s);
    std::vector<double> time_s, error_m;
    std::vector<double> update_ns;
    time_s.reserve(static_cast<std::size_t>(steps));
    error_m.reserve(static_cast<std::size_t>(steps));
    update_ns.reserve(static_cast<std::size_t>(steps));
    const afc_plant_state start = hardware.sample();
    double hold_drift_m = 0.0;
    double last_time_s = NAN;

    for (long k = 0; k < steps; ++k) {
        hardware.read();
        const afc_plant_state &sample = hardware.sample();
        // Chained controllers update upstream first.
        afc_reference_point point;
        const bool tracking = sample.time_s >= hold_s;
        if (tracking) {
            if (afc_reference_eval(&trajectory, sample.time_s - hold_s, &point) != AFC_STATUS_OK) {
                std::fprintf(stderr, "afc_ros2_control_example: the reference: %s\n", afc_last_error());
                return 1;
            }
            double *reference = controller.reference_interfaces();
            std::memcpy(reference, point.pos, sizeof point.pos);
            std::memcpy(reference + 3, point.vel, sizeof point.vel);
            std::memcpy(reference + 6, point.acc, sizeof point.acc);
        }
        const Duration period(k == 0 ? period_s : sample.time_s - last_time_s);
        last_time_s = sample.time_s;
        const auto t0 = std::chrono::steady_clock::now();
        const return_type result = controller.update(Time(sample.time_s), period);
        update_ns.push_back(
            std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count());
        if (result != return_type::OK) {
            std::fprintf(stderr, "afc_ros2_control_example: update at %.3f s: %s\n", sample.time_s, controller.error());
            return 1;
        }
        // The true task error, as the simulator's metrics compute it; during the hold, how far
        // the arm moved from where it was at activation.
        double e2 = 0.0;
        for (int i = 0; i < 3; ++i) {
            const double e = (tracking ? point.pos[i] : start.x[i]) - sample.x[i];
            e2 += e * e;
        }
        if (tracking) {
            time_s.push_back(sample.time_s);
            error_m.push_back(std::sqrt(e2));
        } else {
            hold_drift_m = std::max(hold_drift_m, std::sqrt(e2));
        }
        if (!hardware.write()) {
            std::fprintf(stderr, "afc_ros2_control_example: write at %.3f s: %s\n", sample.time_s, afc_last_error());
            return 1;
        }
    }
    if (controller.on_deactivate() != CallbackReturn::SUCCESS || !hardware.brake_all()) {
        std::fprintf(stderr, "afc_ros2_control_example: on_deactivate: %s\n", controller.error());
        return 1;
    }

    // The figures, in the simulator's order of operations.
    const std::size_t n = error_m.size();
    const double steady_from = time_s[n - 1] + period_s - 2.0;
    double sum = 0.0, max = 0.0, steady = 0.0;
    for (std::size_t k = 0; k < n; ++k) {
        sum += error_m[k] * error_m[k];
        max = std::fmax(max, error_m[k]);
        if (time_s[k] >= steady_from) steady = std::fmax(steady, error_m[k]);
    }
    const afc_output &last = controller.last_output();
    std::printf("{\"example\":\"ros2_control\",\"scenario\":\"D\",\"reading\":\"%s\",\"steps\":%ld,\"hold_s\":%.17g,"
                "\"hold_drift_m\":%.17g,\"task_error_m\":{\"rms\":%.17g,\"max\":%.17g,\"steady_max\":%.17g},"
                "\"factors\":[%.17g,%.17g,%.17g,%.17g]}\n",
                reading == Reading::Sensor ? "sensor" : "model", steps, hold_s, hold_drift_m,
                std::sqrt(sum / static_cast<double>(n)), max, steady, last.factors[0], last.factors[1],
                last.factors[2], last.factors[3]);
    std::sort(update_ns.begin(), update_ns.end());
    std::fprintf(stderr, "afc_ros2_control_example: update() over libafc, %zu calls: p50 %.0f ns, p99 %.0f ns, max %.0f ns\n",
                 update_ns.size(), update_ns[update_ns.size() / 2],
                 update_ns[static_cast<std::size_t>(static_cast<double>(update_ns.size() - 1) * 0.99)],
                 update_ns.back());
    return 0;
}
