/* Replays a recorded run through the exported controller and compares every output with the
 * simulation kernel's: ./replay replay.csv (make check). Exit status 0 when the largest relative
 * difference is at most 1e-12 (expected: 0, bit for bit), 1 otherwise, 2 on a bad file.
 *
 * replay.csv, one line per sample from t = 0 at params.h's sample time, numbers as C99 hex floats
 * (exact): k, counts[3], angles[3], rates[3], references eps deps psi dpsi, then the kernel's
 * v1 v2 u1 u2 theta_d f_front f_back at that sample. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "helitune_controller.h"
#include "params.h"

#define N_FIELDS 21
#define N_EXPECTED 7

static double relative(double a, double b) {
    double d, m;
    if (a == b || (a != a && b != b)) return 0.0;
    d = a > b ? a - b : b - a;
    m = b < 0.0 ? -b : b;
    return m > 1e-300 ? d / m : d / 1e-300;
}

int main(int argc, char **argv) {
    const char *names[N_EXPECTED] = {"v1", "v2", "u1", "u2", "theta_d", "f_front", "f_back"};
    helitune_params params = HELITUNE_PARAMS_INIT;
    helitune_state state;
    helitune_measurements m;
    helitune_references r;
    helitune_outputs out;
    double worst[N_EXPECTED] = {0.0};
    double overall = 0.0;
    char line[2048];
    long rows = 0;
    int i;
    FILE *f;
    if (argc != 2) {
        fprintf(stderr, "usage: %s replay.csv\n", argv[0]);
        return 2;
    }
    f = fopen(argv[1], "r");
    if (!f) {
        perror(argv[1]);
        return 2;
    }
    helitune_init(&state, &params);
    if (!fgets(line, sizeof line, f)) { /* the header */
        fprintf(stderr, "%s: empty\n", argv[1]);
        fclose(f);
        return 2;
    }
    while (fgets(line, sizeof line, f)) {
        double v[N_FIELDS], got[N_EXPECTED];
        char *p = line, *end;
        for (i = 0; i < N_FIELDS; i++) {
            v[i] = strtod(p, &end);
            if (end == p) {
                fprintf(stderr, "%s: row %ld, field %d is not a number\n", argv[1], rows + 1, i + 1);
                fclose(f);
                return 2;
            }
            p = *end == ',' ? end + 1 : end;
        }
        for (i = 0; i < 3; i++) {
            m.counts[i] = (int32_t)v[1 + i];
            m.angles[i] = v[4 + i];
            m.rates[i] = v[7 + i];
        }
        r.eps = v[10];
        r.deps = v[11];
        r.psi = v[12];
        r.dpsi = v[13];
        helitune_step(&state, &m, &r, &out);
        got[0] = out.v1;
        got[1] = out.v2;
        got[2] = out.u1;
        got[3] = out.u2;
        got[4] = out.theta_d;
        got[5] = out.f_front;
        got[6] = out.f_back;
        for (i = 0; i < N_EXPECTED; i++) {
            double d = relative(got[i], v[14 + i]);
            if (d > worst[i]) worst[i] = d;
            if (d > overall) overall = d;
        }
        rows++;
    }
    fclose(f);
    printf("%s: %ld samples of %g s replayed\n", HELITUNE_SOURCE, rows, params.sample_time);
    for (i = 0; i < N_EXPECTED; i++) printf("  %-8s max relative difference %.3g\n", names[i], worst[i]);
    printf("%s (largest %.3g; the limit 1e-12)\n", overall <= 1e-12 ? "SAME as the kernel" : "DIFFERENT", overall);
    return overall <= 1e-12 ? 0 : 1;
}
