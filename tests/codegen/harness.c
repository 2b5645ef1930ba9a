/* A harness that is not shaketable's: it knows only the header's API (st_state, st_reset, st_step, the channel
 * counts and names, st_sample_time_s). It drives the controller with a 2 mm, 5 Hz sine reference and a table that
 * lags it (the reference one sample late), every channel read by its name, and prints one valve current a line. */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include CONTROLLER_HEADER

static double channel(const char *name, double t)
{
    double dt = st_sample_time_s;
    const char *plus = strchr(name, '+');
    if (plus != NULL) {
        int ahead = 0;
        sscanf(plus + 1, "%d", &ahead);
        t += ahead * dt;
    }
    double w = 2.0 * 3.141592653589793 * 5.0;
    if (strncmp(name, "displacement_m", 14) == 0) {
        return 0.002 * sin(w * t);
    }
    if (strncmp(name, "velocity_m_s", 12) == 0) {
        return 0.002 * w * cos(w * t);
    }
    if (strncmp(name, "acceleration_m_s2", 17) == 0) {
        return -0.002 * w * w * sin(w * t);
    }
    return 0.0; /* load pressure, spool: at rest (tared) */
}

int main(void)
{
    st_state s;
    st_reset(&s);
    for (int k = 0; k < 200; k++) {
        double t = k * st_sample_time_s;
        double y[ST_N_MEASUREMENTS], r[ST_N_REFERENCES];
        for (int j = 0; j < ST_N_MEASUREMENTS; j++) {
            y[j] = channel(st_measurement_names[j], t - st_sample_time_s);
        }
        for (int j = 0; j < ST_N_REFERENCES; j++) {
            r[j] = channel(st_reference_names[j], t);
        }
        printf("%.17g\n", st_step(&s, y, r));
    }
    return 0;
}
