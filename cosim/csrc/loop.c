/* The sampled closed loop of the cascade, compiled: cosim/loop.py's run_loop for one run in
 * one foreign call.
 *
 * Per sample k (t_k = k Ts), in the order of cosim/loop.py (see its module docstring):
 *   1. encoder: pos = floor(s / scale * coord / q + 0.5) * q   (cosim/sensors.py, rounding);
 *      pressures p1 + noise[k][0], p2 + noise[k][1] (noise and offset drawn up front);
 *   2. NAME_in_t: position, p1, p2 and ref[i] = ref_ext[k + (i + 1) m], i < HORIZON
 *      (cosim/cascade.py CascadeInLoop.step); NAME_step through the function pointer;
 *   3. log: theta = s / scale, pos / coord, p1, p2 (true), dp_ref, valve voltage, the
 *      voltage applied over [t_k, t_{k+1}) (the DAC output of the command of sample k - 1),
 *      the measured p1, p2 the controller saw and its status word (as a double, exact);
 *   4. the plant advances one sample (pc_advance, RK4) with that applied voltage;
 *   5. DAC of this sample's command: non-finite -> mid-range, clip, round to the LSB grid.
 * Every operation is the one the Python loop does, in the same order and in double (the
 * controller's own precision only inside NAME_in_t / NAME_out_t, converted as ctypes and
 * numpy do: a C cast), so both loops give the same trajectories bit for bit.
 *
 * The controller's structs differ per config and precision; their layout comes from the
 * ctypes mirror (codegen/ctypes_binding.py) in pc_ctrl_layout_t. Units: SI, voltages absolute.
 */
#include <math.h>
#include <stdint.h>
#include <string.h>
#include "pc_plant.h"

#define PC_LOG_COLUMNS 10   /* cosim/cloop.py LOG_COLUMNS, cosim/loop.py LOG_NAMES */

int pc_advance(casadi_real *x, casadi_real u, const casadi_real *p, casadi_real h, int n_sub);

/* void NAME_step(NAME_t *c, const NAME_in_t *in, NAME_out_t *out) */
typedef void (*pc_step_fn)(void *state, const void *in, void *out);

/* Where the fields of NAME_in_t and NAME_out_t are (byte offsets) and how wide a real is. */
typedef struct {
    int64_t real_bytes;    /* 4 (float) or 8 (double) */
    int64_t horizon;       /* entries of in->ref */
    int64_t multiple;      /* inner rate multiple m: ref[i] = ref_ext[k + (i + 1) m] */
    int64_t in_position, in_p1, in_p2, in_ref;
    int64_t out_voltage, out_dp_ref, out_status;
} pc_ctrl_layout_t;

/* Sensor, DAC and geometry numbers, all SI (cosim/sensors.py SensorModel). */
typedef struct {
    double scale;          /* pulley radius [m]: theta = s / scale */
    double coord;          /* load units per rad of arm angle (1, or the pulley radius) */
    double encoder_q;      /* encoder resolution [load units per count] */
    double neutral_V;      /* valve neutral voltage [V] */
    double dac_min_V, dac_max_V, dac_lsb_V;
    double v_applied0;     /* DAC output applied over the first sample [V] */
} pc_io_t;

static void put_real(unsigned char *base, int64_t off, int64_t bytes, double v)
{
    if (bytes == 4) {
        float f = (float)v;
        memcpy(base + off, &f, sizeof f);
    } else {
        memcpy(base + off, &v, sizeof v);
    }
}

static double get_real(const unsigned char *base, int64_t off, int64_t bytes)
{
    if (bytes == 4) {
        float f;
        memcpy(&f, base + off, sizeof f);
        return (double)f;
    }
    {
        double d;
        memcpy(&d, base + off, sizeof d);
        return d;
    }
}

static double dac(const pc_io_t *io, double volts)
{
    double v;
    if (!isfinite(volts)) {
        volts = 0.5 * (io->dac_min_V + io->dac_max_V);
    }
    v = io->dac_min_V > volts ? io->dac_min_V : volts;   /* Python max(volts, min) */
    v = io->dac_max_V < v ? io->dac_max_V : v;           /* Python min(v, max) */
    return io->dac_min_V + floor((v - io->dac_min_V) / io->dac_lsb_V + 0.5) * io->dac_lsb_V;
}

/* Run n samples. x: plant state (PC_NX, updated in place); params: n rows of n_params;
 * noise: n rows of 2 [Pa]; ref_ext: n + m (horizon + 1) references [load units]; log: n rows
 * of PC_LOG_COLUMNS (theta, theta_measured, p1, p2, dp_ref, volts, volts_applied, p1_measured,
 * p2_measured, status). The controller is
 * already reset. Returns n, or the sample k at which the plant state became non-finite.
 * *status_or collects the OR of the controller's status words. */
int pc_run_cascade(double *x, int n, const double *params, int n_params, const double *noise,
                   const double *ref_ext, const pc_io_t *io, pc_step_fn step, void *state, void *in,
                   void *out, const pc_ctrl_layout_t *lay, double h, int n_sub, double *log,
                   uint32_t *status_or)
{
    unsigned char *ib = (unsigned char *)in;
    const unsigned char *ob = (const unsigned char *)out;
    const int64_t rb = lay->real_bytes, m = lay->multiple;
    double v_applied = io->v_applied0;
    uint32_t st = 0u, word;
    int k;
    int64_t i;
    for (k = 0; k < n; ++k) {
        const double s = x[0], p1 = x[2], p2 = x[3];
        const double pos = floor(s / io->scale * io->coord / io->encoder_q + 0.5) * io->encoder_q;
        const double p1m = p1 + noise[2 * (int64_t)k], p2m = p2 + noise[2 * (int64_t)k + 1];
        double volts, y_ref;
        double *row = log + PC_LOG_COLUMNS * (int64_t)k;
        put_real(ib, lay->in_position, rb, pos);
        put_real(ib, lay->in_p1, rb, p1m);
        put_real(ib, lay->in_p2, rb, p2m);
        for (i = 0; i < lay->horizon; ++i) {
            put_real(ib, lay->in_ref + i * rb, rb, ref_ext[k + (i + 1) * m]);
        }
        step(state, in, out);
        volts = get_real(ob, lay->out_voltage, rb);
        y_ref = get_real(ob, lay->out_dp_ref, rb);
        memcpy(&word, ob + lay->out_status, sizeof word);
        st |= word;
        row[0] = s / io->scale;
        row[1] = pos / io->coord;
        row[2] = p1;
        row[3] = p2;
        row[4] = y_ref;
        row[5] = volts;
        row[6] = v_applied;
        row[7] = p1m;
        row[8] = p2m;
        row[9] = (double)word;
        if (pc_advance(x, v_applied - io->neutral_V, params + (int64_t)k * n_params, h, n_sub)) {
            *status_or = st;
            return k;
        }
        v_applied = dac(io, volts);
    }
    *status_or = st;
    return n;
}
