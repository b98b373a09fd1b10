/*
 * The controller embedded in a C host over the afc C ABI, closing the loop on the PUMA 560
 * emulator (the robot's stand-in, behind the same ABI): scenario D, 10 s at 1 kHz, as fast
 * as it computes (the emulator's time is simulated; a real host would sleep to its deadlines).
 *
 * Build against the installed library (tools/install-capi.sh --prefix PREFIX --features emulator):
 *   cc -O2 examples/c/closed_loop.c $(pkg-config --cflags --libs afc) -Wl,-rpath,PREFIX/lib -lm -o closed_loop
 * (PKG_CONFIG_PATH=PREFIX/lib/pkgconfig), or in the source tree, after
 * `cargo build --release -p afc-capi --features full`:
 *   cc -O2 examples/c/closed_loop.c -Icapi/include -DAFC_FEATURE_SCENARIO -DAFC_FEATURE_EMULATOR \
 *      target/release/libafc_capi.a -lm -lpthread -ldl -o closed_loop
 * Run:
 *   ./closed_loop [SCENARIO [SECONDS]]      (default: D 10; SCENARIO a built-in name or a file,
 *                                            e.g. scenarios/D-estimator.toml)
 *
 * stdout: one JSON line, the run's true task error as `puma-sim run D` reports it in
 * summary.json (rms, max, and max over the last 2 s), to the last bit, and the controller's
 * model factors at the end (what a kinematic estimator learned; the configured ones without).
 * stderr: the time of each afc_step call through the ABI (p50, p99, max), measured here.
 */
#include "afc.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "read_file.h"

static int check(afc_status status, const char *what) {
    if (status != AFC_STATUS_OK) {
        fprintf(stderr, "closed_loop: %s: %s: %s\n", what, afc_status_name(status), afc_last_error());
        return 1;
    }
    return 0;
}

static uint64_t now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000u + (uint64_t)ts.tv_nsec;
}

/* The whole file, or NULL. */
static int by_value(const void *a, const void *b) {
    uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv) {
    const char *name = argc > 1 ? argv[1] : "D";
    double seconds = argc > 2 ? atof(argv[2]) : 10.0;
    const char *toml = afc_builtin_scenario(name);
    char *file = NULL;
    if (toml == NULL) toml = file = read_file(name);
    if (toml == NULL || !(seconds > 0.0 && seconds <= 3600.0)) {
        fprintf(stderr, "usage: closed_loop [A|B|C|D|E|D-torque|FILE [SECONDS (0 to 3600)]]\n");
        return 2;
    }

    /* Configure: off the real-time path, may fail. */
    afc_controller *controller = NULL;
    afc_plant *plant = NULL;
    if (check(afc_controller_from_scenario(toml, &controller), "configuring the controller") ||
        check(afc_plant_from_scenario(toml, &plant), "building the emulator")) {
        return 1;
    }
    afc_config config;
    afc_controller_config(controller, &config);
    const long steps = lround(seconds / config.period_s);
    double *time_s = malloc(sizeof(double) * (size_t)steps);
    double *error_m = malloc(sizeof(double) * (size_t)steps);
    uint64_t *step_ns = malloc(sizeof(uint64_t) * (size_t)steps);
    if (time_s == NULL || error_m == NULL || step_ns == NULL) {
        fprintf(stderr, "closed_loop: out of memory\n");
        return 1;
    }

    /* The loop: read the drives, step, write the effort. */
    afc_plant_state state;
    afc_plant_sample(plant, &state);
    double last_time_s = NAN;
    double factors[4] = {NAN, NAN, NAN, NAN};
    long done = 0;
    for (long k = 0; k < steps; k++) {
        afc_reference_point reference;
        afc_reference_at(controller, state.time_s, &reference);
        afc_input input = {0};
        input.dt_s = k == 0 ? config.period_s : state.time_s - last_time_s;
        last_time_s = state.time_s;
        memcpy(input.ref_pos, reference.pos, sizeof input.ref_pos);
        memcpy(input.ref_vel, reference.vel, sizeof input.ref_vel);
        memcpy(input.ref_acc, reference.acc, sizeof input.ref_acc);
        memcpy(input.q, state.q_measured, sizeof input.q);
        memcpy(input.qd, state.qd, sizeof input.qd);
        memcpy(input.x, state.x_measured, sizeof input.x); /* what the sensor measures */
        memcpy(input.xd, state.xd, sizeof input.xd);
        input.hold_adaptation = state.braked; /* per joint: bit j holds joint j + 1 */
        afc_output output;
        uint64_t t0 = now_ns();
        afc_status status = afc_step(controller, &input, &output);
        step_ns[k] = now_ns() - t0;
        if (check(status, "afc_step")) {
            return 1;
        }
        memcpy(factors, output.factors, sizeof factors);
        /* The true task error, as the simulator's metrics compute it. */
        double ex = reference.pos[0] - state.x[0];
        double ey = reference.pos[1] - state.x[1];
        double ez = reference.pos[2] - state.x[2];
        time_s[k] = state.time_s;
        error_m[k] = sqrt(ex * ex + ey * ey + ez * ez);
        done = k + 1;
        if (check(afc_plant_tick(plant, output.effort, &state), "the emulator's tick")) {
            break;
        }
    }

    /* The figures, in the simulator's order of operations. */
    double simulated_s = time_s[done - 1] + config.period_s;
    double steady_from = simulated_s - 2.0;
    double sum = 0.0, max = 0.0, steady = 0.0;
    for (long k = 0; k < done; k++) {
        sum += error_m[k] * error_m[k];
        max = fmax(max, error_m[k]);
        if (time_s[k] >= steady_from) {
            steady = fmax(steady, error_m[k]);
        }
    }
    printf("{\"scenario\":\"%s\",\"steps\":%ld,\"task_error_m\":{\"rms\":%.17g,\"max\":%.17g,\"steady_max\":%.17g},"
           "\"factors\":[%.17g,%.17g,%.17g,%.17g]}\n",
           name, done, sqrt(sum / (double)done), max, steady, factors[0], factors[1], factors[2], factors[3]);
    qsort(step_ns, (size_t)done, sizeof(uint64_t), by_value);
    fprintf(stderr, "closed_loop: afc_step through the C ABI, %ld calls: p50 %.0f ns, p99 %.0f ns, max %.0f ns\n",
            done, (double)step_ns[done / 2], (double)step_ns[(long)((double)(done - 1) * 0.99)],
            (double)step_ns[done - 1]);

    afc_plant_free(plant);
    afc_controller_free(controller);
    free(time_s);
    free(error_m);
    free(step_ns);
    free(file);
    return done == steps ? 0 : 1;
}
