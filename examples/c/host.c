/* A plain C99 host of libclustray: a quad from arrays, one closest hit, one occlusion query.
 *
 *   gcc -std=c99 -Wall -Werror -pedantic host.c $(pkg-config --cflags --libs clustray)
 */
#include <clustray.h>

#include <math.h>
#include <stdio.h>

#define CHECK(call)                                                                       \
    do {                                                                                  \
        clustray_error code_ = (call);                                                    \
        if (code_ != CLUSTRAY_OK) {                                                       \
            fprintf(stderr, "%s: %s: %s\n", #call, clustray_error_name(code_),             \
                    clustray_last_error_message());                                       \
            return 1;                                                                     \
        }                                                                                 \
    } while (0)

int main(void) {
    static const float positions[] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
    static const uint32_t indices[] = {0, 1, 2, 0, 2, 3};
    clustray_device *device = NULL;
    clustray_scene *scene = NULL;
    clustray_ray rays[2] = {{{0.75f, 0.25f, 1.0f}, 0.0f, {0.0f, 0.0f, -1.0f}, INFINITY},
                            {{5.0f, 5.0f, 1.0f}, 0.0f, {0.0f, 0.0f, -1.0f}, INFINITY}};
    clustray_hit hits[2];
    uint8_t occluded[2];
    clustray_trace_options opts;

    printf("clustray %s\n", clustray_version());
    if (clustray_trace(NULL, rays, hits, 2, NULL) != CLUSTRAY_ERROR_NULL_ARGUMENT) return 1;
    CHECK(clustray_device_new(CLUSTRAY_BACKEND_EMBREE, 1, &device));
    CHECK(clustray_scene_new_from_arrays(device, positions, 4, indices, 2, &scene));
    CHECK(clustray_trace_options_init(&opts));
    opts.order = CLUSTRAY_ORDER_CLUSTERED;
    CHECK(clustray_trace(scene, rays, hits, 2, &opts));
    CHECK(clustray_occluded(scene, rays, occluded, 2, NULL));
    printf("hit primitive %u at t = %g; second ray: %s\n", (unsigned)hits[0].primitive,
           (double)hits[0].t, hits[1].primitive == CLUSTRAY_INVALID_ID ? "miss" : "hit");
    if (hits[0].primitive != 0 || fabsf(hits[0].t - 1.0f) > 1e-5f) return 1;
    if (hits[1].primitive != CLUSTRAY_INVALID_ID || occluded[0] != 1 || occluded[1] != 0) return 1;
    CHECK(clustray_scene_release(scene));
    CHECK(clustray_device_release(device));
    return 0;
}
