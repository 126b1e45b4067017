/* Batch transmittance through the C ABI, timed: the median of REPEAT passes of
 * nonexp_grid_transmittance over the segments of a CSV (6 numbers a line).
 *
 *   ./throughput GRID SEGMENTS.csv REPEAT      prints segments_per_s=... */

#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "nonexp.h"

static int by_value(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv) {
    if (argc != 4) {
        fprintf(stderr, "usage: %s GRID SEGMENTS.csv REPEAT\n", argv[0]);
        return 2;
    }
    int repeat = atoi(argv[3]);
    FILE *csv = fopen(argv[2], "r");
    if (!csv || repeat < 1) {
        fprintf(stderr, "cannot read %s\n", argv[2]);
        return 2;
    }
    size_t capacity = 1 << 16, count = 0;
    float *segments = malloc(capacity * 6 * sizeof(float));
    float v[6];
    while (fscanf(csv, "%f,%f,%f,%f,%f,%f", &v[0], &v[1], &v[2], &v[3], &v[4], &v[5]) == 6) {
        if (count == capacity) {
            capacity *= 2;
            segments = realloc(segments, capacity * 6 * sizeof(float));
        }
        for (int i = 0; i < 6; i++) segments[6 * count + i] = v[i];
        count++;
    }
    fclose(csv);
    NonexpGrid *grid = NULL;
    if (nonexp_grid_open(argv[1], &grid) != NONEXP_STATUS_OK) {
        fprintf(stderr, "%s\n", nonexp_last_error());
        return 1;
    }
    float *out = malloc(count * sizeof(float));
    double *passes = malloc(repeat * sizeof(double));
    for (int r = 0; r < repeat; r++) {
        struct timespec a, b;
        clock_gettime(CLOCK_MONOTONIC, &a);
        if (nonexp_grid_transmittance(grid, segments, count, NULL, out) != NONEXP_STATUS_OK) {
            fprintf(stderr, "%s\n", nonexp_last_error());
            return 1;
        }
        clock_gettime(CLOCK_MONOTONIC, &b);
        passes[r] = (double)(b.tv_sec - a.tv_sec) + 1e-9 * (double)(b.tv_nsec - a.tv_nsec);
    }
    qsort(passes, repeat, sizeof(double), by_value);
    double sum = 0;
    for (size_t i = 0; i < count; i++) sum += out[i];
    printf("segments=%zu sum_T=%.6f segments_per_s=%.6e\n", count, sum, (double)count / passes[repeat / 2]);
    nonexp_grid_free(grid);
    free(out);
    free(passes);
    free(segments);
    return 0;
}
