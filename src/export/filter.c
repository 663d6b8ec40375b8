/* ======== The peer laws' filter ======== */

/* The second-order Butterworth low-pass filter of src/control/laws/filter.rs
 * (Butterworth2, itself a port of PX4's LowPassFilter2p), per axis of a
 * 3-vector; its type qs_butterworth2 is in the header. */

/* Butterworth2::new (started = 0) and Butterworth2::at_rest (started = 1). */
static inline void qs_peer_filter_init(qs_butterworth2 *f, qs_real cutoff_hz, int at_rest) {
    memset(f, 0, sizeof *f);
    f->cutoff_hz = cutoff_hz;
    f->b[0] = QS_R(1.0);
    f->started = at_rest;
}

/* pi and 2 cos(pi/4), as the Rust code's f64 constants. */
#define QS_PEER_PI QS_R(3.141592653589793)
#define QS_PEER_TWO_COS_PI_4 QS_R(1.4142135623730951)

/* Butterworth2::set_dt: the coefficients for the sample period dt (s), made again only when it changes. */
static inline void qs_peer_filter_set_dt(qs_butterworth2 *f, qs_real dt) {
    qs_real fs, ohm, c, b0;
    if (dt == f->dt || dt != dt || dt <= QS_R(0.0)) {
        return;
    }
    f->dt = dt;
    fs = QS_R(1.0) / dt;
    if (f->cutoff_hz != f->cutoff_hz || f->cutoff_hz <= QS_R(0.0) || f->cutoff_hz >= QS_R(0.5) * fs) {
        f->b[0] = QS_R(1.0);
        f->b[1] = f->b[2] = f->a[0] = f->a[1] = QS_R(0.0);
        return;
    }
    ohm = QS_TAN(QS_PEER_PI * f->cutoff_hz / fs);
    c = QS_R(1.0) + QS_PEER_TWO_COS_PI_4 * ohm + ohm * ohm;
    b0 = ohm * ohm / c;
    f->b[0] = b0;
    f->b[1] = QS_R(2.0) * b0;
    f->b[2] = b0;
    f->a[0] = QS_R(2.0) * (ohm * ohm - QS_R(1.0)) / c;
    f->a[1] = (QS_R(1.0) - QS_PEER_TWO_COS_PI_4 * ohm + ohm * ohm) / c;
}

/* Butterworth2::apply: one sample; the first one (unless at rest) resets the filter to it. */
static inline void qs_peer_filter_apply(qs_butterworth2 *f, const qs_real x[3], qs_real y[3]) {
    const qs_real b0 = f->b[0], b1 = f->b[1], b2 = f->b[2], a1 = f->a[0], a2 = f->a[1];
    int i;
    if (!f->started) {
        const qs_real s = b0 + b1 + b2;
        f->started = 1;
        for (i = 0; i < 3; i++) {
            f->d1[i] = x[i] / s;
            f->d2[i] = f->d1[i];
        }
    }
    for (i = 0; i < 3; i++) {
        const qs_real d0 = x[i] - f->d1[i] * a1 - f->d2[i] * a2;
        y[i] = d0 * b0 + f->d1[i] * b1 + f->d2[i] * b2;
        f->d2[i] = f->d1[i];
        f->d1[i] = d0;
    }
}

