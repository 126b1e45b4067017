/* Opens a grid, marches segments through it and samples free flights, through the C ABI.
 *
 *   cc capi/examples/march.c -Icapi/include libnonexp_capi.a -lpthread -ldl -lm -o march
 *   ./march GRID SIGMA
 *
 * GRID must be the unit cube [0, 1]^3 filled with extinction SIGMA in exponential mode (what
 * `nonexp import` makes of a constant .npy): the program checks every result against the
 * closed form exp(-SIGMA L) and exits 1 on a mismatch, 0 when all agree. */

#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "nonexp.h"

static int failures = 0;

static void check(const char *what, double got, double expected, double tolerance) {
    int ok = fabs(got - expected) <= tolerance;
    printf("%-44s %.7f (expected %.7f) %s\n", what, got, expected, ok ? "ok" : "MISMATCH");
    failures += !ok;
}

int main(int argc, char **argv) {
    if (argc != 3) {
        fprintf(stderr, "usage: %s GRID SIGMA\n", argv[0]);
        return 2;
    }
    double sigma = atof(argv[2]);

    /* The core: the kernel, its inverse and the step. */
    double tau = nonexp_optical_depth(0.25, 0.3);
    check("f(f^-1(0.25, 0.3), 0.3)", nonexp_transmittance(tau, 0.3), 0.25, 1e-15);
    check("step(1, 0.5, 1) = e^-0.5", nonexp_step(1.0, 0.5, 1.0), exp(-0.5), 1e-15);
    check("step(0.75, 0.5, 0) = 0.5 (linear)", nonexp_step(0.75, 0.5, 0.0), 0.5, 0.0);

    /* Errors are codes plus a message. */
    NonexpGrid *missing = NULL;
    NonexpStatus status = nonexp_grid_open("no/such/grid.nxg", &missing);
    printf("opening a missing file: status %d, \"%s\"\n", (int)status, nonexp_last_error());
    failures += status != NONEXP_STATUS_IO || missing != NULL;

    NonexpGrid *grid = NULL;
    status = nonexp_grid_open(argv[1], &grid);
    if (status != NONEXP_STATUS_OK) {
        fprintf(stderr, "%s\n", nonexp_last_error());
        return 1;
    }
    printf("opened %s: %u^3 voxels\n", argv[1], nonexp_grid_resolution(grid));

    /* Three segments: straight through (length 1), half way in (0.5), and missing the cube. */
    float segments[3][6] = {
        {-1.0f, 0.5f, 0.5f, 2.0f, 0.5f, 0.5f},
        {0.5f, 0.5f, -1.0f, 0.5f, 0.5f, 0.5f},
        {-1.0f, 2.0f, 0.5f, 2.0f, 2.0f, 0.5f},
    };
    double inside[3] = {1.0, 0.5, 0.0};
    float t[3];
    NonexpMarchOptions exact = {0.0f, false};
    status = nonexp_grid_transmittance(grid, &segments[0][0], 3, &exact, t);
    failures += status != NONEXP_STATUS_OK;
    for (int i = 0; i < 3; i++) {
        char what[64];
        snprintf(what, sizeof what, "T of segment %d (%.1f inside)", i, inside[i]);
        check(what, t[i], exp(-sigma * inside[i]), 2e-6);
    }

    /* Free flights: where T falls to u, from the cube's face at x = 0 (1 along the segment). */
    float u[3] = {0.9f, 0.9f, 0.5f}, distance[3];
    uint32_t voxel[9];
    status = nonexp_grid_sample(grid, &segments[0][0], u, 3, NULL, distance, voxel);
    failures += status != NONEXP_STATUS_OK;
    check("free flight distance, u = 0.9", distance[0], 1.0 - log(0.9) / sigma, 1e-5);
    printf("segment 2 leaves the cube: distance %f, voxel %u\n", distance[2], voxel[6]);
    failures += !isnan(distance[2]) || voxel[6] != UINT32_MAX;

    /* A bad option is refused, with a message. */
    NonexpMarchOptions bad = {-1.0f, false};
    status = nonexp_grid_transmittance(grid, &segments[0][0], 3, &bad, t);
    printf("a negative step: status %d, \"%s\"\n", (int)status, nonexp_last_error());
    failures += status != NONEXP_STATUS_INVALID_ARGUMENT;

    nonexp_grid_free(grid);
    printf("%s\n", failures ? "FAILED" : "all results agree with the closed forms");
    return failures ? 1 : 0;
}
