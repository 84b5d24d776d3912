/*
 * libFuzzer harness for a generated controller's NAME_step (see docs/benchmarks.md, "Fuzzing").
 *
 * Built by tests/fuzz/build_fuzzer.py with clang -fsanitize=fuzzer,address,undefined. The build
 * writes fz_config.h, which defines FZ_NAME / FZ_UNAME and includes generated/NAME/NAME.c, so that
 * the harness sees the plausibility limits (UNAME_POS_LIM, UNAME_P_MIN, UNAME_P_MAX) of the code
 * under test. NAME_fl.c is compiled separately.
 *
 * Input bytes -> a sequence of calls. Each call starts with one opcode byte:
 *   0xFF            NAME_reset(position): position from the next value (may be NaN); it returns
 *                   OK for a plausible position, else BAD_INPUT and leaves init's state (payload kept);
 *   0xFE            NAME_set_payload(kg): kg from the next value (plausible in [0, MAX_PAYLOAD_KG],
 *                   special or raw, may be NaN or out of range);
 *   otherwise       NAME_step; bits 0-1 pick how position is made, bits 2-3 p1, bits 4-5 p2,
 *                   bits 6-7 the preview ref[HORIZON]:
 *                   0 plausible (2 bytes mapped into the valid range), 1 special value (NaN,
 *                   +-Inf, denormals, +-0, huge, just inside/outside a limit: 1 byte index),
 *                   2 raw bits of a NAME_real_t, 3 nominal (position 0, pressure mid-range).
 *                   For ref, 2 sets one entry (index byte + raw value), the rest hold position.
 *
 * Every call must satisfy (abort() with a message otherwise, which libFuzzer reports):
 *   P1 valve_voltage is finite and within [VALVE_MIN_V, VALVE_MAX_V];
 *   P2 a non-finite or out-of-limit position, p1 or p2 (a sensor fault) gives BAD_INPUT; without a
 *      prediction flag (POSITION_PREDICTED, PRESSURE_PREDICTED: codegen.sensor_predict_s, docs/firmware.md
 *      "Faults") it comes alone, gives the neutral voltage, and leaves the state bytes unchanged but
 *      the phase, which advances by one call (the GPC keeps the caller's schedule), and the gap it
 *      took (sync, missed, gpc_skipped; advance_phase); with one, the call ran on predicted values
 *      (P1, P4 hold) and the shadow gets the same call;
 *   P7 a non-finite ref on a GPC call with valid sensors (a reference fault, issue 18) is not
 *      BAD_INPUT: it gives REF_LIMITED and leaves the GPC state (theta_prev, dtheta, ddp,
 *      dp_ref, but for the first sample's seeding of theta_prev and dp_ref, and the shift of theta_prev
 *      by the error of predicted positions before it) unchanged, while the
 *      inner loop runs (P1, P4 still hold); a ref equal to a
 *      position within +-REF_LIMIT is never REF_LIMITED;
 *   P3 SINGULAR gives the neutral voltage; SATURATED gives exactly VALVE_MIN_V or VALVE_MAX_V;
 *   P4 the state stays finite (no NaN/Inf is ever stored);
 *   P5 a plausible sample (inputs within limits, ref = position) never reports BAD_INPUT;
 *   P6 set_payload returns BAD_INPUT, and leaves the state bytes unchanged, exactly when kg is
 *      non-finite or outside [0, MAX_PAYLOAD_KG]; otherwise OK (the shadow gets the same call).
 * After the sequence, recovery: NOMINAL_TAIL valid samples are fed; none may report BAD_INPUT,
 * and each output must equal bit for bit that of a shadow controller which received only the
 * calls that were not rejected (BAD_INPUT without a prediction flag), and for each rejected one the gap
 * it took (the garbage left no trace but the time it took).
 * The model-based plausibility check (issue 16, SENSOR_FAULT) is held off in c and shadow (res_skip
 * at RES_WAIT or above before every call: fuzzed sequences are physically implausible and would latch
 * it; the frozen-reading check likewise, by hold_frozen_check_off) and "the state" is ctl_t up to the
 * check's bookkeeping (res_y and after, the last fields).
 * A third instance, live, gets every call with the check active (ASan/UBSan see its code):
 *   P8 its valve_voltage is finite and within range, and SENSOR_FAULT without a prediction flag gives
 *      the neutral voltage.
 */
#include <float.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fz_config.h"

#define FZ_CAT_(a, b) a##b
#define FZ_CAT(a, b) FZ_CAT_(a, b)
#define F(x) FZ_CAT(FZ_NAME, x)
#define U(x) FZ_CAT(FZ_UNAME, x)

typedef F(_real_t) real_t;
typedef F(_t) ctl_t;
typedef F(_in_t) in_t;
typedef F(_out_t) out_t;

#define HORIZON U(_HORIZON)
#define VMIN U(_VALVE_MIN_V)
#define VMAX U(_VALVE_MAX_V)
#define VNEUTRAL U(_VALVE_NEUTRAL_V)
#define ST_SAT U(_STATUS_SATURATED)
#define ST_BAD U(_STATUS_BAD_INPUT)
#define ST_SING U(_STATUS_SINGULAR)
#define POS_LIM U(_POS_LIM)
#define P_MIN U(_P_MIN)
#define P_MAX U(_P_MAX)
#define MAX_PAYLOAD U(_MAX_PAYLOAD_KG)
#define MULTIPLE U(_INNER_RATE_MULTIPLE)
#define ST_REF U(_STATUS_REF_LIMITED)
#define REF_LIMIT U(_REF_LIMIT)

/* one rejected call, as docs/firmware.md specifies it: the gap it took is remembered (sync bit 4,
 * missed + 1 up to UINT32_MAX, on a GPC call one more skipped GPC sample capped at 4, a pending
 * fill included) and the phase advances */
static void advance_phase(ctl_t *x)
{
    if ((x->sync & 4u) == 0u) {
        x->missed = 0u;   /* a gap counts from the last call that set s_prev (NAME_miss) */
    }
    x->sync |= 4u;
    if (x->missed < 0xFFFFFFFFu) {
        x->missed += 1u;
    }
    if (x->phase == 0u) {
        x->gpc_skipped = x->gpc_skipped >= 3u ? 4u : x->gpc_skipped + 1u;
    }
    x->phase = x->phase + 1u >= MULTIPLE ? 0u : x->phase + 1u;
}
#define ST_OK U(_STATUS_OK)
#define ST_PRED (U(_STATUS_POSITION_PREDICTED) | U(_STATUS_PRESSURE_PREDICTED))

#ifndef FZ_MAX_CALLS
#define FZ_MAX_CALLS 2048
#endif
#define NOMINAL_TAIL 64

/* A test of the harness itself (tests/test_fuzz.py): a band of +-FZ_SELFTEST_BAND V about neutral
 * instead of [VALVE_MIN_V, VALVE_MAX_V], which any non-neutral output breaks. */
#ifdef FZ_SELFTEST_BAND
#undef VMIN
#undef VMAX
#define VMIN (VNEUTRAL - (real_t)(FZ_SELFTEST_BAND))
#define VMAX (VNEUTRAL + (real_t)(FZ_SELFTEST_BAND))
#endif

#define CHECK(cond, what)                                                                      \
    do {                                                                                       \
        if (!(cond)) {                                                                         \
            fprintf(stderr, "fuzz_step: property violated: %s (call %ld, V = %.9g, status %u)\n", \
                    what, call_index, (double)out.valve_voltage, (unsigned)out.status);          \
            abort();                                                                           \
        }                                                                                      \
    } while (0)

typedef struct {
    const uint8_t *p;
    size_t n;
} bytes_t;

static uint8_t take_u8(bytes_t *b)
{
    uint8_t v = 0u;
    if (b->n > 0u) {
        v = b->p[0];
        b->p++;
        b->n--;
    }
    return v;
}

static real_t take_raw(bytes_t *b)
{
    unsigned char buf[sizeof(real_t)] = {0};
    real_t v;
    size_t k = b->n < sizeof(real_t) ? b->n : sizeof(real_t);
    memcpy(buf, b->p, k);
    b->p += k;
    b->n -= k;
    memcpy(&v, buf, sizeof v);
    return v;
}

static real_t special(uint8_t i)
{
    const real_t table[] = {
        (real_t)NAN, -(real_t)NAN, (real_t)INFINITY, -(real_t)INFINITY, (real_t)0.0, -(real_t)0.0,
        (real_t)0x1p-149f, -(real_t)0x1p-149f, (real_t)(FLT_MIN / 4.0f), (real_t)0x1p-1074,  /* denormals */
        (real_t)FLT_MAX, -(real_t)FLT_MAX, (real_t)1e30, (real_t)-1e30, (real_t)1e38, (real_t)-1e38,
        POS_LIM, -POS_LIM, P_MIN, P_MAX, (real_t)1.0e5, (real_t)7.0e5, (real_t)1.0, (real_t)-1.0,
    };
    const size_t n = sizeof table / sizeof table[0];
    real_t v = table[i % n];
    /* the upper half of the index steps just outside the value (one ulp): limit edges */
    if ((i / n) % 2u == 1u) {
        v = sizeof(real_t) == sizeof(float) ? (real_t)nextafterf((float)v, (float)INFINITY)
                                            : (real_t)nextafter((double)v, INFINITY);
    }
    return v;
}

static real_t plausible(bytes_t *b, real_t lo, real_t hi)
{
    unsigned u = (unsigned)take_u8(b) | ((unsigned)take_u8(b) << 8);
    return lo + (hi - lo) * (real_t)u / (real_t)65535.0;
}

static real_t make_value(bytes_t *b, unsigned kind, real_t lo, real_t hi, real_t nominal)
{
    switch (kind) {
    case 0u: return plausible(b, lo, hi);
    case 1u: return special(take_u8(b));
    case 2u: return take_raw(b);
    default: return nominal;
    }
}

static int finite_real(real_t v) { return isfinite((double)v) != 0; }

/* The frozen-reading check (issue 16) held off on the model instance, as res_skip holds off the
 * residual check: no repeat counted yet and no last change of the position, so this call cannot
 * flag a frozen reading (the live instance keeps it on: P8). */
static void hold_frozen_check_off(ctl_t *c)
{
    c->res_n = 0u;
    c->res_ds = (real_t)0.0;
}

static int in_limits(real_t v, real_t lo, real_t hi) { return finite_real(v) && v >= lo && v <= hi; }

static int same_out(const out_t *a, const out_t *b)
{
    return memcmp(&a->valve_voltage, &b->valve_voltage, sizeof(real_t)) == 0 &&
           memcmp(&a->dp_ref, &b->dp_ref, sizeof(real_t)) == 0 && memcmp(&a->u_aux, &b->u_aux, sizeof(real_t)) == 0 &&
           a->status == b->status;
}

static int state_finite(const ctl_t *c)
{
    /* every field but the two trailing integers (saturation, phase) is a real_t */
    const size_t n = offsetof(ctl_t, saturation) / sizeof(real_t);
    const real_t *r = (const real_t *)(const void *)c;
    size_t i;
    for (i = 0u; i < n; ++i) {
        if (!finite_real(r[i])) {
            return 0;
        }
    }
    return 1;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static ctl_t c, shadow, before, live;
    static in_t in;
    static out_t out, out_shadow, out_live;
    const size_t state_size = offsetof(ctl_t, res_y);   /* the controller without the check's bookkeeping */
    bytes_t b = {data, size};
    const real_t p_mid = (P_MIN + P_MAX) / (real_t)2.0;
    long call_index = 0;
    real_t last_pos = (real_t)0.0;  /* the last position the controller accepted */
    unsigned i;

    F(_init)(&c);
    F(_init)(&shadow);
    F(_init)(&live);
    memset(&out, 0, sizeof out);
    while (b.n > 0u && call_index < FZ_MAX_CALLS) {
        const uint8_t op = take_u8(&b);
        int bad_expected, gpc_call, ref_finite = 1, ref_is_position;
        uint32_t seeds;
        ++call_index;
        if (op == 0xFFu) {
            const real_t pos = make_value(&b, take_u8(&b) & 3u, -POS_LIM, POS_LIM, (real_t)0.0);
            ctl_t zero;
            const int good = in_limits(pos, -POS_LIM, POS_LIM);
            uint32_t st;
            memset(&zero, 0, sizeof zero);
            (void)F(_set_payload)(&zero, c.payload_kg);   /* reset keeps the payload told */
            st = F(_reset)(&c, pos);
            (void)F(_reset)(&shadow, pos);
            (void)F(_reset)(&live, pos);
            CHECK(st == (good ? ST_OK : ST_BAD), "reset returns BAD_INPUT exactly for a bad position");
            if (good) {
                last_pos = pos;
                (void)F(_reset)(&zero, pos);
            } else {
                F(_init)(&zero);                          /* init's state, the payload told kept */
                (void)F(_set_payload)(&zero, c.payload_kg);
            }
            CHECK(memcmp(&c, &zero, sizeof c) == 0, "reset with a bad position leaves init's state");
            continue;
        }
        if (op == 0xFEu) {
            const real_t kg = make_value(&b, take_u8(&b) & 3u, (real_t)0.0, MAX_PAYLOAD, (real_t)1.0);
            const int valid = in_limits(kg, (real_t)0.0, MAX_PAYLOAD);
            uint32_t st, st_shadow;
            before = c;
            st = F(_set_payload)(&c, kg);
            (void)F(_set_payload)(&live, kg);
            if (valid) {
                CHECK(st == ST_OK, "P6 a payload in [0, MAX] is accepted");
                st_shadow = F(_set_payload)(&shadow, kg);
                CHECK(st_shadow == ST_OK && memcmp(&c, &shadow, state_size) == 0, "P6 shadow takes the same payload");
            } else {
                CHECK(st == ST_BAD, "P6 a bad payload is BAD_INPUT");
                CHECK(memcmp(&before, &c, sizeof c) == 0, "P6 a bad payload leaves the state unchanged");
            }
            CHECK(state_finite(&c), "P4 state finite");
            continue;
        }
        in.position = make_value(&b, op & 3u, -POS_LIM, POS_LIM, (real_t)0.0);
        in.p1 = make_value(&b, (op >> 2) & 3u, P_MIN, P_MAX, p_mid);
        in.p2 = make_value(&b, (op >> 4) & 3u, P_MIN, P_MAX, p_mid);
        switch ((op >> 6) & 3u) {
        case 0u: {
            const real_t r = plausible(&b, -POS_LIM, POS_LIM);
            for (i = 0u; i < HORIZON; ++i) in.ref[i] = r;
            break;
        }
        case 1u: {
            const real_t r = special(take_u8(&b));
            for (i = 0u; i < HORIZON; ++i) in.ref[i] = r;
            break;
        }
        case 2u: {
            const unsigned k = (unsigned)take_u8(&b) % HORIZON;
            for (i = 0u; i < HORIZON; ++i) in.ref[i] = in.position;
            in.ref[k] = take_raw(&b);
            break;
        }
        default:
            for (i = 0u; i < HORIZON; ++i) in.ref[i] = in.position;
            break;
        }
        ref_is_position = 1;
        for (i = 0u; i < HORIZON; ++i) {
            ref_finite &= finite_real(in.ref[i]);
            ref_is_position &= memcmp(&in.ref[i], &in.position, sizeof(real_t)) == 0;
        }
        gpc_call = c.phase == 0u;
        /* the first plausible sample seeds theta_prev (1) and dp_ref (2); after predicted positions (8) it
         * shifts theta_prev by the prediction's error (NAME_resync) */
        seeds = c.sync & 11u;
        bad_expected = !in_limits(in.position, -POS_LIM, POS_LIM) || !in_limits(in.p1, P_MIN, P_MAX) ||
                       !in_limits(in.p2, P_MIN, P_MAX);
        F(_step)(&live, &in, &out_live);
        CHECK(finite_real(out_live.valve_voltage) && out_live.valve_voltage >= VMIN && out_live.valve_voltage <= VMAX,
              "P8 valve_voltage finite and in range with the check active");
        if ((out_live.status & U(_STATUS_SENSOR_FAULT)) && !(out_live.status & ST_PRED)) {
            CHECK(out_live.valve_voltage == VNEUTRAL, "P8 SENSOR_FAULT gives the neutral voltage");
        }
        c.res_skip = UINT32_MAX;
        shadow.res_skip = UINT32_MAX;
        hold_frozen_check_off(&c);
        hold_frozen_check_off(&shadow);
        before = c;
        F(_step)(&c, &in, &out);

        CHECK(finite_real(out.valve_voltage), "P1 valve_voltage finite");
        CHECK(out.valve_voltage >= VMIN && out.valve_voltage <= VMAX, "P1 valve_voltage within [min, max]");
        CHECK(finite_real(out.dp_ref) && finite_real(out.u_aux), "outputs dp_ref, u_aux finite");
        if (bad_expected) {
            CHECK((out.status & ST_BAD) && (out.status == ST_BAD || (out.status & ST_PRED)), "P2 bad input flagged BAD_INPUT");
        }
        if ((out.status & ST_PRED) != 0u) {
            CHECK(out.status & (ST_BAD | U(_STATUS_SENSOR_FAULT)), "P2 a prediction comes with a sensor fault");
        }
        if ((out.status & ST_BAD) && !(out.status & ST_PRED)) {
            CHECK(out.status == ST_BAD, "P2 BAD_INPUT comes alone");
            CHECK(out.valve_voltage == VNEUTRAL, "P2 BAD_INPUT gives the neutral voltage");
            advance_phase(&before);
            CHECK(memcmp(&before, &c, state_size) == 0, "P2 BAD_INPUT leaves the state unchanged but the phase");
            advance_phase(&shadow);
        } else {
            /* the shadow sees only the calls the controller accepted (or ran on predicted values); a
             * predicted y comes from the check's bookkeeping (res_y and after), which the rejected calls
             * moved in c alone: the shadow takes c's before such a call */
            if ((out.status & U(_STATUS_PRESSURE_PREDICTED)) != 0u) {
                memcpy((unsigned char *)&shadow + state_size, (const unsigned char *)&before + state_size,
                       sizeof shadow - state_size);
            }
            F(_step)(&shadow, &in, &out_shadow);
            CHECK(same_out(&out, &out_shadow), "garbage left no trace (output = shadow's)");
            CHECK(memcmp(&c, &shadow, state_size) == 0, "garbage left no trace (state = shadow's)");
            if (in_limits(in.position, -POS_LIM, POS_LIM)) {
                last_pos = in.position;   /* not a bad position whose call was predicted */
            }
        }
        if (!bad_expected && gpc_call && !ref_finite) {
            CHECK(out.status & ST_REF, "P7 a non-finite ref on a GPC call is REF_LIMITED");
            CHECK(((seeds & 9u) != 0u || memcmp(&before.theta_prev, &c.theta_prev, sizeof c.theta_prev) == 0) &&
                      ((seeds & 2u) != 0u || memcmp(&before.dp_ref, &c.dp_ref, sizeof c.dp_ref) == 0),
                  "P7 a non-finite ref leaves the GPC state unchanged");
            CHECK(memcmp(&before.dtheta, &c.dtheta, sizeof c.dtheta) == 0 && memcmp(&before.ddp, &c.ddp, sizeof c.ddp) == 0,
                  "P7 a non-finite ref leaves the GPC increments unchanged");
        }
        if (!bad_expected && gpc_call && ref_is_position && in.position >= -REF_LIMIT && in.position <= REF_LIMIT) {
            CHECK(!(out.status & ST_REF), "P7 a ref at a position within the limit is not REF_LIMITED");
        }
        if (!gpc_call) {
            CHECK(!(out.status & ST_REF), "P7 only GPC calls read ref");
        }
        if (out.status & ST_SING) {
            CHECK(out.valve_voltage == VNEUTRAL, "P3 SINGULAR gives the neutral voltage");
        }
        if (out.status & ST_SAT) {
            CHECK(out.valve_voltage == VMIN || out.valve_voltage == VMAX, "P3 SATURATED gives min or max");
        }
        CHECK(state_finite(&c), "P4 state finite");
        if (!bad_expected && ref_is_position) {
            CHECK(!(out.status & ST_BAD), "P5 plausible sample accepted");
        }
    }

    /* recovery: a run of valid samples at rest where the controller is */
    for (i = 0u; i < NOMINAL_TAIL; ++i) {
        unsigned k;
        ++call_index;
        in.position = last_pos;
        in.p1 = p_mid;
        in.p2 = p_mid;
        for (k = 0u; k < HORIZON; ++k) in.ref[k] = in.position;
        c.res_skip = UINT32_MAX;
        shadow.res_skip = UINT32_MAX;
        hold_frozen_check_off(&c);
        hold_frozen_check_off(&shadow);
        F(_step)(&c, &in, &out);
        F(_step)(&shadow, &in, &out_shadow);
        CHECK(!(out.status & ST_BAD), "recovery: valid samples after garbage are accepted");
        CHECK(finite_real(out.valve_voltage) && out.valve_voltage >= VMIN && out.valve_voltage <= VMAX,
              "recovery: valve_voltage valid");
        CHECK(same_out(&out, &out_shadow), "recovery: output = shadow's");
    }
    return 0;
}
