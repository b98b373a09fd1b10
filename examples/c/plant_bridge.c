/*
 * A drive bridge in C: the robot's side of the trio's wire contract, as a C or C++ drive or
 * EtherCAT process would speak it. The drive's logic is the library's (afc_drive_*, the same
 * state machine as puma-plant's): command acceptance, lateness, the grace window, the brake,
 * the e-stop's latch (requests on <ns>/estop, answered on <ns>/estop_ack) and the joint limits
 * of the scenario; this file keeps only the I/O and the clock. It plays the plant exactly as
 * `puma-plant run` does: a
 * 1 kHz loop on absolute deadlines (clock_nanosleep, TIMER_ABSTIME); at kT it publishes the
 * state on <ns>/state; at the drives' output latch kT + L (afc_drives.latch_s) it takes the
 * newest acceptable command from <ns>/command and integrates the period, until L with the
 * command in force and from L with the new one; a command answering an older state is late
 * (PUMA_FAULT_LATE_COMMAND). After each state it notifies <ns>/state_ready (a controller may
 * wake on the sample). Command loss is counted in periods it ran: it holds the command in
 * force for the grace window (--command-timeout-ms), then brakes and flags
 * PUMA_FAULT_COMMAND_LOST; its own late wake-ups integrate the skipped periods with the command
 * in force and are not loss. With --lockstep it advances only when the command answering its
 * last state has arrived.
 *
 * The physics is the PUMA 560 emulator through the afc C ABI: the stand-in for real drives.
 * Replace afc_plant_* with your drives' read and write, and the rest stays. Unlike puma-plant it
 * keeps no checkpoint: a restarted bridge starts with the e-stop released (a real drive keeps
 * the latch and gives it back with afc_drive_restore).
 *
 * Build against the installed library (tools/install-capi.sh --prefix PREFIX --features full):
 *   cc -O2 examples/c/plant_bridge.c $(pkg-config --cflags --libs afc) -Wl,-rpath,PREFIX/lib -lm -o plant_bridge
 * (PKG_CONFIG_PATH=PREFIX/lib/pkgconfig), or in the source tree, after
 * `cargo build --release -p afc-capi --features full`:
 *   cc -O2 examples/c/plant_bridge.c -Icapi/include -DAFC_FEATURE_SCENARIO -DAFC_FEATURE_EMULATOR -DAFC_FEATURE_WIRE \
 *      target/release/libafc_capi.a -lm -lpthread -ldl -o plant_bridge
 * Run, beside `puma-controller run` and `puma-monitor` on the same namespace:
 *   ./plant_bridge --scenario D --ns puma [--lockstep --duration 10] [--out DIR]
 *                  [--command-timeout-ms 30] [--fifo 80] [--mlock] [--cpu 0] [--pm-qos global|cpu|off]
 */
#define _GNU_SOURCE
#include "afc.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <sched.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <time.h>
#include <unistd.h>
#include "read_file.h"

/* Lockstep: re-send the state this often while waiting (the channel keeps no history). */
#define RESEND_NS 50000000ull

static volatile sig_atomic_t stop_requested = 0;
static void on_signal(int sig) { (void)sig; stop_requested = 1; }

static uint64_t now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000ull + (uint64_t)ts.tv_nsec;
}

static void sleep_until(uint64_t t) {
    struct timespec ts = {(time_t)(t / 1000000000ull), (long)(t % 1000000000ull)};
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL); /* EINTR: the caller re-checks */
}

/* Absolute deadlines epoch + k period; a late wake-up skips the missed periods and counts them. */
typedef struct {
    uint64_t epoch_ns, period_ns, next, skipped_total, late_wakeups;
    int last_was_late;
} schedule;

static schedule schedule_new(uint64_t epoch_ns, uint64_t period_ns) {
    uint64_t now = now_ns();
    schedule s = {epoch_ns, period_ns, 0, 0, 0, 0};
    if (now > epoch_ns) s.next = (now - epoch_ns + period_ns - 1) / period_ns;
    return s;
}

/* Returns 0 once a stop was requested. A wake-up a whole period or more late is counted. */
static int schedule_wait(schedule *s, uint64_t *deadline, uint64_t *wake, uint64_t *skipped) {
    uint64_t now = now_ns();
    uint64_t late = now > s->epoch_ns ? (now - s->epoch_ns) / s->period_ns : 0;
    *skipped = 0;
    if (late > s->next) {
        *skipped = late - s->next;
        s->next = late;
    }
    *deadline = s->epoch_ns + s->next * s->period_ns;
    while (now_ns() < *deadline) {
        if (stop_requested) return 0;
        sleep_until(*deadline);
    }
    if (stop_requested) return 0;
    *wake = now_ns();
    /* Late: woke a period after the deadline, or skipped periods (not the skip that follows a
     * late wake-up: the same stall). */
    int woke_late = *wake - *deadline >= s->period_ns;
    if (woke_late || (*skipped > 0 && !s->last_was_late)) s->late_wakeups++;
    s->last_was_late = woke_late;
    s->skipped_total += *skipped;
    s->next++;
    return 1;
}

typedef struct {
    uint64_t ticks, skipped_periods, late_wakeups;
} report;

typedef struct {
    afc_plant *plant;
    puma_wire *wire;
    afc_drives drives;
    afc_drive *drive; /* the drive's logic: what the drives do at each latch */
    uint32_t estop_engaged;
    uint64_t period_ns, latch_ns, epoch_ns, seq;
    afc_plant_state next; /* the state at the next deadline, integrated at the latch */
    int have_next;
    double effort[3];
    int have_command;
    puma_command_v1 command;
    uint64_t command_applied_ns;
    uint32_t faults, brake; /* the bridge's own event bits (a diverged step); the brake in force */
    puma_state_v1 last_published;
    report r;
} bridge;

/* Drains <ns>/command into the drive logic; the newest command it accepts is the one in force.
 * Whether one came. A command answering a state older than `due` missed its own latch: the
 * logic counts it late (PUMA_SEQ_NONE: no such check, as in lockstep). */
static int take_commands(bridge *b, uint64_t now, uint64_t due) {
    int fresh = 0;
    puma_command_v1 c;
    while (puma_receive_command(b->wire, &c) == PUMA_STATUS_OK) {
        afc_drive_command dc = {c.seq, c.state_seq, c.state_sampled_ns, {c.effort[0], c.effort[1], c.effort[2]},
                                c.kind, c.mode};
        uint32_t accepted = 0;
        afc_drive_offer_command(b->drive, &dc, due, &accepted);
        if (accepted) {
            b->command = c;
            b->have_command = 1;
            fresh = 1;
        }
    }
    if (fresh) b->command_applied_ns = now;
    return fresh;
}

/* Takes the e-stop requests waiting, hands each to the drive logic and answers it; they act
 * from this latch on. */
static void take_estops(bridge *b, uint64_t now) {
    puma_estop_v1 r;
    while (puma_receive_estop(b->wire, &r) == PUMA_STATUS_OK) {
        uint32_t engaged = 0;
        int accepted = afc_drive_offer_estop(b->drive, r.action, b->seq, &engaged) == AFC_STATUS_OK;
        /* An unknown action is refused (AFC_STATUS_BAD_ENUM) and changes nothing. */
        if (accepted) b->estop_engaged = engaged;
        else engaged = b->estop_engaged;
        puma_estop_ack_v1 ack;
        memset(&ack, 0, sizeof ack);
        ack.request_seq = r.seq;
        ack.request_publish_ns = r.publish_ns;
        ack.received_ns = now;
        ack.tick = b->seq > 0 ? b->seq - 1 : 0; /* the state whose latch this is */
        ack.plant_time_s = b->last_published.plant_time_s;
        ack.action = r.action;
        ack.source = r.source;
        ack.pid = r.pid;
        ack.accepted = (uint32_t)accepted;
        ack.engaged = engaged;
        puma_answer_estop(b->wire, &ack);
    }
}

static void set_brake(bridge *b, uint32_t joints) {
    afc_plant_set_brake(b->plant, joints);
    b->brake = joints;
}

/* The latch: the drive logic says what the drives do over the coming period. */
static void arm_command(bridge *b) {
    afc_drive_output d;
    afc_drive_latch(b->drive, b->seq, &d);
    memcpy(b->effort, d.effort, sizeof b->effort);
    uint32_t joints = d.brake ? 7u : 0u;
    if (b->brake != joints) set_brake(b, joints);
}

/* One period with the effort in force; a diverged step is refused (state held) and flagged. */
static afc_plant_state integrate(bridge *b) {
    afc_plant_state s;
    if (afc_plant_tick(b->plant, b->effort, &s) != AFC_STATUS_OK) {
        b->faults |= PUMA_FAULT_DIVERGED;
        afc_plant_sample(b->plant, &s);
    }
    return s;
}

static int publish(bridge *b, const afc_plant_state *s, uint64_t deadline, uint64_t sampled, uint32_t extra) {
    puma_state_v1 st;
    memset(&st, 0, sizeof st);
    /* The drive watches what its encoders measure: a tripped limit shows in this state and
     * brakes from the next latch. */
    uint32_t drive_flags = 0;
    afc_drive_observe(b->drive, s->q_measured, s->qd, NULL);
    afc_drive_take_flags(b->drive, &drive_flags);
    afc_drive_counters counters;
    afc_drive_get_counters(b->drive, &counters);
    uint32_t f = b->faults | drive_flags | extra;
    if (s->saturated) f |= PUMA_FAULT_SATURATED;
    if (s->at_end_stop) f |= PUMA_FAULT_END_STOP;
    if (s->braked) f |= PUMA_FAULT_BRAKED;
    st.seq = b->seq;
    st.plant_time_s = s->time_s;
    st.tick_epoch_ns = b->epoch_ns;
    st.period_ns = b->period_ns;
    st.deadline_ns = deadline;
    st.sampled_ns = sampled;
    memcpy(st.q, s->q_measured, sizeof st.q);
    memcpy(st.qd, s->qd, sizeof st.qd);
    memcpy(st.x, s->x_measured, sizeof st.x);
    memcpy(st.xd, s->xd, sizeof st.xd);
    memcpy(st.q_true, s->q, sizeof st.q_true);
    memcpy(st.motor_current_a, s->motor_current_a, sizeof st.motor_current_a);
    memcpy(st.motor_voltage_v, s->motor_voltage_v, sizeof st.motor_voltage_v);
    memcpy(st.joint_torque_nm, s->joint_torque_nm, sizeof st.joint_torque_nm);
    memcpy(st.applied_effort, s->applied_effort, sizeof st.applied_effort);
    st.command_seq = b->have_command ? b->command.seq : PUMA_SEQ_NONE;
    st.command_applied_ns = b->command_applied_ns;
    st.command_state_sampled_ns = b->have_command ? b->command.state_sampled_ns : 0;
    st.stale_command_ticks = counters.stale_command_ticks;
    st.rejected_commands = counters.rejected_commands;
    st.faults = f;
    st.saturated_joints = s->saturated;
    puma_status status = puma_publish_state(b->wire, &st);
    if (status != PUMA_STATUS_OK) {
        fprintf(stderr, "plant_bridge: %s: %s\n", puma_status_name(status), puma_last_error());
        return 0;
    }
    b->last_published = st;
    /* A controller may wake on it; with none listening, nothing is sent. */
    if (puma_notify(b->wire) != PUMA_STATUS_OK) {
        fprintf(stderr, "plant_bridge: notifying state_ready: %s\n", puma_last_error());
        return 0;
    }
    b->seq++;
    b->r.ticks = b->seq;
    /* DIVERGED is reported once per event (the drive logic reports its own events once). */
    b->faults &= ~PUMA_FAULT_DIVERGED;
    return 1;
}

/* One real-time tick: publish the state of this deadline (integrated at the last latch),
 * sleep until the latch, take the freshest command, integrate up to the next deadline. */
static int tick(bridge *b, uint64_t deadline, uint64_t wake) {
    if (!b->have_next) afc_plant_sample(b->plant, &b->next);
    if (!publish(b, &b->next, deadline, wake, 0)) return 0;
    uint64_t due = b->seq - 1;
    sleep_until(deadline + b->latch_ns);
    uint64_t now = now_ns();
    take_estops(b, now);
    take_commands(b, now, due);
    arm_command(b);
    b->next = integrate(b);
    b->have_next = 1;
    return 1;
}

static int run_realtime(bridge *b, uint64_t max_ticks) {
    b->epoch_ns = now_ns() + 2 * b->period_ns;
    schedule sch = schedule_new(b->epoch_ns, b->period_ns);
    uint64_t deadline, wake, skipped;
    int ok = 1;
    while (ok && schedule_wait(&sch, &deadline, &wake, &skipped)) {
        if (max_ticks && b->seq >= max_ticks) break;
        for (uint64_t k = 0; k < skipped; k++) { /* physics does not wait */
            b->next = integrate(b);
            b->have_next = 1;
        }
        ok = tick(b, deadline, wake);
    }
    b->r.skipped_periods = sch.skipped_total;
    b->r.late_wakeups = sch.late_wakeups;
    return ok;
}

static int run_lockstep(bridge *b, uint64_t max_ticks, uint64_t timeout_ns) {
    afc_plant_state s;
    afc_plant_sample(b->plant, &s);
    for (;;) {
        uint64_t now = now_ns();
        if (!publish(b, &s, now, now, 0)) return 0;
        if ((max_ticks && b->seq >= max_ticks) || stop_requested) return 1;
        uint64_t answered = b->seq - 1, waited_since = now_ns(), resent_at = waited_since;
        for (;;) {
            now = now_ns();
            take_commands(b, now, PUMA_SEQ_NONE);
            uint32_t done = 0;
            afc_drive_answers(b->drive, answered, &done);
            if (done) break;
            if (stop_requested) return 1;
            if (now - waited_since > timeout_ns) {
                fprintf(stderr, "plant_bridge: lockstep: no command answered state %llu within %llu ms\n",
                        (unsigned long long)answered, (unsigned long long)(timeout_ns / 1000000));
                return 0;
            }
            if (now - resent_at > RESEND_NS) {
                resent_at = now;
                puma_publish_state(b->wire, &b->last_published);
                puma_notify(b->wire);
            }
            puma_wait(b->wire, 10000000ull);
        }
        take_estops(b, now_ns());
        arm_command(b);
        s = integrate(b);
    }
}

static long resident_kb(void) {
    FILE *f = fopen("/proc/self/status", "r");
    char line[256];
    long kb = 0;
    while (f && fgets(line, sizeof line, f)) {
        if (sscanf(line, "VmRSS: %ld kB", &kb) == 1) break;
    }
    if (f) fclose(f);
    return kb;
}

static void usage(void) {
    fprintf(stderr,
            "usage: plant_bridge [--scenario A|B|C|D|E|D-torque|FILE] [--ns NAME] [--lockstep] [--duration S]\n"
            "                    [--out DIR] [--command-timeout-ms MS (0-50, default 30)] [--fifo PRIO] [--mlock]\n"
            "                    [--cpu N] [--pm-qos global|cpu|off]\n");
}

int main(int argc, char **argv) {
    const char *scenario = "D", *ns = "puma", *out = NULL;
    int lockstep = 0, mlock = 0, fifo = 0, cpu = -1;
    const char *pm_qos = "off";
    double duration = 0.0, timeout_ms = 30.0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--lockstep")) lockstep = 1;
        else if (!strcmp(a, "--mlock")) mlock = 1;
        else if (!strcmp(a, "-h") || !strcmp(a, "--help")) { usage(); return 0; }
        else if (v && !strcmp(a, "--scenario")) { scenario = v; i++; }
        else if (v && !strcmp(a, "--ns")) { ns = v; i++; }
        else if (v && !strcmp(a, "--out")) { out = v; i++; }
        else if (v && !strcmp(a, "--duration")) { duration = atof(v); i++; }
        else if (v && !strcmp(a, "--command-timeout-ms")) { timeout_ms = atof(v); i++; }
        else if (v && !strcmp(a, "--fifo")) { fifo = atoi(v); i++; }
        else if (v && !strcmp(a, "--cpu")) { cpu = atoi(v); i++; }
        else if (v && !strcmp(a, "--pm-qos")) { pm_qos = v; i++; }
        else { fprintf(stderr, "plant_bridge: unknown or incomplete option `%s`\n", a); usage(); return 2; }
    }
    if (duration < 0.0 || !(timeout_ms > 0.0 && timeout_ms <= 50.0)) {
        fprintf(stderr, "plant_bridge: --duration must be positive, --command-timeout-ms above 0 and at most 50\n");
        return 2;
    }
    if (strcmp(pm_qos, "global") && strcmp(pm_qos, "cpu") && strcmp(pm_qos, "off")) {
        fprintf(stderr, "plant_bridge: --pm-qos `%s`: expected global, cpu or off\n", pm_qos);
        return 2;
    }

    /* Configure: everything that may fail or allocate, before the loop. */
    const char *toml = afc_builtin_scenario(scenario);
    char *file = NULL;
    if (toml == NULL) {
        file = read_file(scenario);
        if (file == NULL) {
            fprintf(stderr, "plant_bridge: unknown scenario `%s`: not a built-in name nor a readable file\n", scenario);
            return 2;
        }
        toml = file;
    }
    bridge b;
    memset(&b, 0, sizeof b);
    afc_status st = afc_plant_from_scenario(toml, &b.plant);
    if (st != AFC_STATUS_OK) {
        fprintf(stderr, "plant_bridge: scenario %s: %s\n", scenario, afc_last_error());
        return 1;
    }
    afc_plant_drives(b.plant, &b.drives);
    b.period_ns = (uint64_t)llround(b.drives.period_s * 1e9);
    b.latch_ns = (uint64_t)llround(b.drives.latch_s * 1e9);
    if (!lockstep && b.latch_ns == 0) {
        fprintf(stderr, "plant_bridge: plant.latch_substeps = 0 (no dead time) is for offline runs and lockstep only\n");
        return 2;
    }
    uint64_t grace_periods = (uint64_t)ceil(timeout_ms * 1e6 / (double)b.period_ns);
    if (grace_periods == 0) grace_periods = 1;
    if (afc_drive_new(b.plant, grace_periods, &b.drive) != AFC_STATUS_OK) {
        fprintf(stderr, "plant_bridge: %s\n", afc_last_error());
        return 1;
    }
    uint64_t max_ticks = duration > 0.0 ? (uint64_t)llround(duration / b.drives.period_s) + 1 : 0;

    char timer_slack[64] = "on, 1 ns", fifo_s[96] = "off", cpu_s[96] = "off", mlock_s[96] = "off", pm_qos_s[160] = "off";
    if (prctl(PR_SET_TIMERSLACK, 1UL) != 0) snprintf(timer_slack, sizeof timer_slack, "refused: %s", strerror(errno));
    if (mlock) {
        if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) snprintf(mlock_s, sizeof mlock_s, "on");
        else snprintf(mlock_s, sizeof mlock_s, "refused: %s", strerror(errno));
    }
    if (cpu >= 0) {
        cpu_set_t set;
        CPU_ZERO(&set);
        CPU_SET(cpu, &set);
        if (sched_setaffinity(0, sizeof set, &set) == 0) snprintf(cpu_s, sizeof cpu_s, "on, cpu %d", cpu);
        else snprintf(cpu_s, sizeof cpu_s, "refused: %s", strerror(errno));
    }
    if (fifo) {
        struct sched_param p = {.sched_priority = fifo};
        if (sched_setscheduler(0, SCHED_FIFO, &p) == 0) snprintf(fifo_s, sizeof fifo_s, "on, priority %d", fifo);
        else snprintf(fifo_s, sizeof fifo_s, "refused: %s", strerror(errno));
    }
    /* PM QoS, as puma-plant does: the global request lives while the file stays open (it is
     * released when the process ends, however it ends); the per-CPU one is restored at exit. */
    int dma_latency_fd = -1;
    char cpu_qos_path[128] = "", cpu_qos_before[32] = "";
    if (!strcmp(pm_qos, "global")) {
        int32_t zero = 0;
        dma_latency_fd = open("/dev/cpu_dma_latency", O_WRONLY | O_CLOEXEC);
        if (dma_latency_fd >= 0 && write(dma_latency_fd, &zero, sizeof zero) == (ssize_t)sizeof zero) {
            snprintf(pm_qos_s, sizeof pm_qos_s, "on, /dev/cpu_dma_latency held at 0 us");
        } else {
            snprintf(pm_qos_s, sizeof pm_qos_s, "refused: /dev/cpu_dma_latency: %s", strerror(errno));
        }
    } else if (!strcmp(pm_qos, "cpu")) {
        if (cpu < 0) {
            snprintf(pm_qos_s, sizeof pm_qos_s, "refused: the per-CPU form needs a pinned CPU (--cpu)");
        } else {
            snprintf(cpu_qos_path, sizeof cpu_qos_path, "/sys/devices/system/cpu/cpu%d/power/pm_qos_resume_latency_us", cpu);
            FILE *q = fopen(cpu_qos_path, "r+");
            if (q && fgets(cpu_qos_before, sizeof cpu_qos_before, q) && fseek(q, 0, SEEK_SET) == 0
                && fputs("n/a", q) >= 0 && fflush(q) == 0) {
                cpu_qos_before[strcspn(cpu_qos_before, "\n")] = 0;
                snprintf(pm_qos_s, sizeof pm_qos_s, "on, cpu %d pm_qos_resume_latency_us n/a (was %s)", cpu, cpu_qos_before);
            } else {
                snprintf(pm_qos_s, sizeof pm_qos_s, "refused: %s: %s", cpu_qos_path, strerror(errno));
                cpu_qos_path[0] = 0;
            }
            if (q) fclose(q);
        }
    }

    puma_status ws = puma_wire_open(ns, PUMA_ROLE_PLANT, &b.wire);
    if (ws != PUMA_STATUS_OK) {
        fprintf(stderr, "plant_bridge: %s: %s\n", puma_status_name(ws), puma_last_error());
        afc_plant_free(b.plant);
        return 1;
    }
    /* Readiness, for a supervisor: the ports are open. */
    printf("plant_bridge: ready\n");
    fflush(stdout);
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal; /* no SA_RESTART: clock_nanosleep returns at once */
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    fprintf(stderr, "plant_bridge: scenario %s on namespace `%s`, %s, period %llu us\n", scenario, ns,
            lockstep ? "lockstep" : "real time", (unsigned long long)(b.period_ns / 1000));

    long rss_start = resident_kb();
    int ok = lockstep ? run_lockstep(&b, max_ticks, 10000000000ull) : run_realtime(&b, max_ticks);
    /* An orderly end: a last state flagged SHUTDOWN. */
    afc_plant_state s;
    afc_plant_sample(b.plant, &s);
    uint64_t now = now_ns();
    publish(&b, &s, now, now, PUMA_FAULT_SHUTDOWN);
    long rss_end = resident_kb();
    afc_drive_counters c;
    afc_drive_get_counters(b.drive, &c);
    if (out) {
        char path[4096];
        snprintf(path, sizeof path, "%s/plant.json", out);
        FILE *f = fopen(path, "w");
        if (!f) {
            fprintf(stderr, "plant_bridge: writing %s: %s\n", path, strerror(errno));
            ok = 0;
        } else {
            fprintf(f,
                    "{\n  \"scenario\": \"%s\",\n  \"bridge\": \"examples/c/plant_bridge.c\",\n"
                    "  \"rt_options\": {\"fifo\": \"%s\", \"cpu\": \"%s\", \"mlock\": \"%s\", \"timer_slack\": \"%s\", "
                    "\"pm_qos\": \"%s\"},\n"
                    "  \"report\": {\"ticks\": %llu, \"stale_command_ticks\": %llu, \"rejected_commands\": %llu, "
                    "\"command_lost_ticks\": %llu, \"command_lost_events\": %llu, \"skipped_periods\": %llu, "
                    "\"late_commands\": %llu, \"late_wakeups\": %llu, \"longest_command_gap\": %llu, "
                    "\"estop_engagements\": %llu, \"estop_releases\": %llu, \"estop_ticks\": %llu, "
                    "\"limit_trips\": %llu, \"limit_ticks\": %llu},\n"
                    "  \"resident_kb\": {\"start\": %ld, \"end\": %ld}\n}\n",
                    scenario, fifo_s, cpu_s, mlock_s, timer_slack, pm_qos_s, (unsigned long long)b.r.ticks,
                    (unsigned long long)c.stale_command_ticks, (unsigned long long)c.rejected_commands,
                    (unsigned long long)c.command_lost_ticks, (unsigned long long)c.command_lost_events,
                    (unsigned long long)b.r.skipped_periods, (unsigned long long)c.late_commands,
                    (unsigned long long)b.r.late_wakeups, (unsigned long long)c.longest_command_gap,
                    (unsigned long long)c.estop_engagements, (unsigned long long)c.estop_releases,
                    (unsigned long long)c.estop_ticks, (unsigned long long)c.limit_trips,
                    (unsigned long long)c.limit_ticks, rss_start, rss_end);
            fclose(f);
        }
    }
    fprintf(stderr, "plant_bridge: %llu ticks, %llu without a fresh command, %llu commands rejected\n",
            (unsigned long long)b.r.ticks, (unsigned long long)c.stale_command_ticks,
            (unsigned long long)c.rejected_commands);
    puma_wire_close(b.wire);
    afc_drive_free(b.drive);
    afc_plant_free(b.plant);
    free(file);
    if (dma_latency_fd >= 0) close(dma_latency_fd);
    if (cpu_qos_path[0]) {
        FILE *q = fopen(cpu_qos_path, "w");
        if (q) {
            fputs(cpu_qos_before, q);
            fclose(q);
        }
    }
    return ok ? 0 : 1;
}
