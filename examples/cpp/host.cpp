// A C++ host of libclustray, built with g++ through pkg-config or with CMake through
// find_package(clustray) (CMakeLists.txt). Always: makes a scene from arrays (a square of two
// triangles), checks traced hits and occlusion against their closed forms on both backends,
// and renders a tiny image whose background and square are checked too. Given a scene, also:
// loads it, traces a batch of rays in clustered and random order and checks the hits agree
// exactly, checks occlusion against the hits, renders a small image with its layers and AOVs
// while following its progress, and cancels a long render from a second thread. Exit code 0
// when every check passes.
//
//   g++ -std=c++17 -Wall -Wextra -Werror host.cpp $(pkg-config --cflags --libs clustray)
//   ./a.out [scenes/cornell-box.obj [--small [--leak]]]
//
// --small: few rays and a tiny image (for valgrind). --leak (after --small): deliberately
// never releases the scenes, so the leak check of the test can be seen to work.

#include <clustray.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace {

// Turns a clustray status into an exception carrying the thread's last error message.
void check(clustray_error code, const char* what) {
    if (code != CLUSTRAY_OK) {
        throw std::runtime_error(std::string(what) + ": " + clustray_error_name(code) + ": " +
                                 clustray_last_error_message());
    }
}

void expect(bool ok, const std::string& what) {
    if (!ok) throw std::runtime_error("check failed: " + what);
}

// Owns one reference to a device.
class Device {
public:
    Device(clustray_backend backend, uint32_t threads) {
        check(clustray_device_new(backend, threads, &handle_), "clustray_device_new");
    }
    ~Device() { clustray_device_release(handle_); }
    Device(const Device&) = delete;
    Device& operator=(const Device&) = delete;
    clustray_device* get() const { return handle_; }

private:
    clustray_device* handle_ = nullptr;
};

// Owns one reference to a scene.
class Scene {
public:
    Scene(const Device& device, const char* path) {
        check(clustray_scene_new_from_obj(device.get(), path, &handle_),
              "clustray_scene_new_from_obj");
    }
    // A scene from vertex positions (3 floats each) and triangles (3 indices each).
    Scene(const Device& device, const float* positions, size_t vertices,
          const uint32_t* indices, size_t triangles) {
        check(clustray_scene_new_from_arrays(device.get(), positions, vertices, indices,
                                             triangles, &handle_),
              "clustray_scene_new_from_arrays");
    }
    ~Scene() {
        if (!leak) clustray_scene_release(handle_);
    }
    static bool leak;
    Scene(const Scene&) = delete;
    Scene& operator=(const Scene&) = delete;
    const clustray_scene* get() const { return handle_; }

    std::vector<clustray_hit> trace(const std::vector<clustray_ray>& rays,
                                    clustray_order order) const {
        clustray_trace_options opts;
        check(clustray_trace_options_init(&opts), "clustray_trace_options_init");
        opts.order = order;
        opts.seed = 42;
        std::vector<clustray_hit> hits(rays.size());
        check(clustray_trace(handle_, rays.data(), hits.data(), rays.size(), &opts),
              "clustray_trace");
        return hits;
    }

    std::vector<uint8_t> occluded(const std::vector<clustray_ray>& rays,
                                  clustray_order order) const {
        clustray_trace_options opts;
        check(clustray_trace_options_init(&opts), "clustray_trace_options_init");
        opts.order = order;
        std::vector<uint8_t> occ(rays.size());
        check(clustray_occluded(handle_, rays.data(), occ.data(), rays.size(), &opts),
              "clustray_occluded");
        return occ;
    }

private:
    clustray_scene* handle_ = nullptr;
};

bool Scene::leak = false;

bool same_hit(const clustray_hit& a, const clustray_hit& b) {
    return std::memcmp(&a, &b, sizeof a) == 0;
}

bool near(float a, float b, float tol) { return std::fabs(a - b) <= tol; }

// The square [-1, 1]^2 in the plane z = 0: triangle 0 below its diagonal y = x, 1 above.
const float kPositions[] = {-1, -1, 0, 1, -1, 0, 1, 1, 0, -1, 1, 0};
const uint32_t kIndices[] = {0, 1, 2, 0, 2, 3};

// Rays straight down from z = 2 over [-1.5, 1.5]^2, off the square's edges and diagonal.
// The direction has length 2, so a hit is at t = 1.
std::vector<clustray_ray> grid_rays(int n) {
    std::vector<clustray_ray> rays;
    for (int i = 0; i < n; ++i) {
        for (int j = 0; j < n; ++j) {
            clustray_ray r{};
            r.origin[0] = -1.5f + 3.0f * (float(i) + 0.5f) / float(n);
            r.origin[1] = -1.5f + 3.0f * (float(j) + 0.3f) / float(n);
            r.origin[2] = 2.0f;
            r.direction[2] = -2.0f;
            r.tnear = 0.0f;
            r.tfar = INFINITY;
            rays.push_back(r);
        }
    }
    return rays;
}

// The square on one backend: hits, occlusion and a tiny image against their closed forms.
void check_square(clustray_backend backend, const char* name) {
    Device device(backend, 2);
    Scene scene(device, kPositions, 4, kIndices, 2);

    std::vector<clustray_ray> rays = grid_rays(12);
    std::vector<clustray_hit> hits = scene.trace(rays, CLUSTRAY_ORDER_AUTO);
    size_t inside = 0;
    for (size_t k = 0; k < rays.size(); ++k) {
        const float x = rays[k].origin[0], y = rays[k].origin[1];
        const clustray_hit& h = hits[k];
        const std::string what = std::string(name) + " ray " + std::to_string(k);
        if (std::fabs(x) > 1.0f || std::fabs(y) > 1.0f) {
            expect(h.primitive == CLUSTRAY_INVALID_ID && std::isinf(h.t), what + " misses");
            continue;
        }
        ++inside;
        // Barycentrics of the hit point (x, y) in triangle (v0, v1, v2) or (v0, v2, v3).
        const bool lower = y < x;
        const float u = lower ? (x - y) / 2 : (x + 1) / 2;
        const float v = lower ? (y + 1) / 2 : (y - x) / 2;
        expect(h.primitive == (lower ? 0u : 1u), what + " hits its triangle");
        expect(near(h.t, 1.0f, 1e-5f), what + " hits at t = 1");
        expect(near(h.u, u, 1e-5f) && near(h.v, v, 1e-5f), what + " barycentrics");
        expect(h.normal[0] == 0.0f && h.normal[1] == 0.0f && near(h.normal[2], 4.0f, 1e-5f),
               what + " normal cross(v1 - v0, v2 - v0) = (0, 0, 4)");
    }
    expect(inside > 0 && inside < rays.size(), "some rays hit, some miss");

    // Occluded just beyond the square, free just before it.
    std::vector<clustray_ray> beyond = rays, before = rays;
    for (size_t k = 0; k < rays.size(); ++k) {
        beyond[k].tfar = 1.01f;
        before[k].tfar = 0.99f;
    }
    auto occ_beyond = scene.occluded(beyond, CLUSTRAY_ORDER_AUTO);
    auto occ_before = scene.occluded(before, CLUSTRAY_ORDER_AUTO);
    for (size_t k = 0; k < rays.size(); ++k) {
        const bool hit = hits[k].primitive != CLUSTRAY_INVALID_ID;
        expect(occ_beyond[k] == (hit ? 1 : 0) && occ_before[k] == 0,
               std::string(name) + " occlusion of ray " + std::to_string(k));
    }
    std::printf("%s: %zu rays, %zu hits, as the closed form says\n", name, rays.size(), inside);

    // A 16x16 image from z = 4 with a 60 degree field of view: the square covers the middle
    // 43% of each axis. The corners see only the white environment (radiance 1); the middle
    // is a grey Lambertian plane under that environment, so every pixel there has the same
    // expected value, its albedo, strictly between 0 and 1.
    clustray_render_options ro;
    check(clustray_render_options_init(&ro), "clustray_render_options_init");
    ro.width = ro.height = 16;
    ro.spp = 16;
    ro.max_depth = 3;
    ro.use_camera = 1;
    ro.camera = clustray_camera{{0, 0, 4}, {0, 0, 0}, {0, 1, 0}, 60.0f};
    std::vector<float> rgba(16 * 16 * 4);
    check(clustray_render(scene.get(), &ro, rgba.data(), rgba.size(), nullptr, 0, nullptr, 0),
          "clustray_render");
    auto pixel = [&](int px, int py, int c) { return rgba[4 * (16 * py + px) + c]; };
    for (int c = 0; c < 3; ++c) {
        expect(near(pixel(0, 0, c), 1.0f, 1e-4f) && near(pixel(15, 15, c), 1.0f, 1e-4f),
               "corner pixels show the environment");
    }
    double mean = 0.0, lo = INFINITY, hi = -INFINITY;
    for (int py = 6; py < 10; ++py) {
        for (int px = 6; px < 10; ++px) {
            const float g = pixel(px, py, 1);
            expect(std::isfinite(g), "finite pixel");
            mean += g / 16.0;
            lo = std::fmin(lo, g);
            hi = std::fmax(hi, g);
        }
    }
    expect(mean > 0.05 && mean < 0.95, "the square is grey");
    expect(hi - lo < 0.1 * mean, "the square is evenly lit");
    std::printf("%s: rendered 16x16, background 1, square %.3f (%.3f..%.3f)\n", name, mean, lo,
                hi);
}

std::vector<clustray_ray> random_rays(const Scene& scene, size_t n, uint32_t seed) {
    float lo[3], hi[3];
    check(clustray_scene_bounds(scene.get(), lo, hi), "clustray_scene_bounds");
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> unit(0.0f, 1.0f);
    std::vector<clustray_ray> rays(n);
    for (auto& r : rays) {
        for (int k = 0; k < 3; ++k) {
            // Strictly inside the box, away from the walls.
            float margin = 0.02f * (hi[k] - lo[k]);
            r.origin[k] = lo[k] + margin + (hi[k] - lo[k] - 2 * margin) * unit(rng);
            r.direction[k] = 2.0f * unit(rng) - 1.0f;
        }
        r.tnear = 0.0f;
        r.tfar = INFINITY;
    }
    return rays;
}

// The loaded scene at `path`: errors, agreement between orders and threads, occlusion, a
// render with its layers, AOVs and progress, and a cancelled render.
void check_scene(const char* path, bool small) {
    // Errors come back as codes with a message naming the problem.
    clustray_device* no_device = nullptr;
    expect(clustray_device_new(CLUSTRAY_BACKEND_EMBREE, 0, nullptr) ==
               CLUSTRAY_ERROR_NULL_ARGUMENT,
           "NULL out-pointer is rejected");
    expect(clustray_device_new(12345, 0, &no_device) == CLUSTRAY_ERROR_INVALID_ARGUMENT &&
               no_device == nullptr,
           "unknown backend is rejected");

    Device device(CLUSTRAY_BACKEND_EMBREE, small ? 2 : 0);
    {
        clustray_scene* missing = nullptr;
        clustray_error code =
            clustray_scene_new_from_obj(device.get(), "no/such/scene.obj", &missing);
        expect(code == CLUSTRAY_ERROR_IO && missing == nullptr, "missing OBJ gives IO");
        expect(std::strstr(clustray_last_error_message(), "no/such/scene.obj") != nullptr,
               "message names the missing file");
    }

    Scene scene(device, path);
    size_t triangles = 0;
    check(clustray_scene_triangle_count(scene.get(), &triangles), "triangle count");
    std::printf("loaded %s: %zu triangles\n", path, triangles);

    // Closest hits in every order: exactly the same answers, in our order.
    const size_t n = small ? 300 : 50000;
    std::vector<clustray_ray> rays = random_rays(scene, n, 7);
    rays[n / 2].origin[0] = NAN;  // an invalid ray: a miss, never a crash
    auto clustered = scene.trace(rays, CLUSTRAY_ORDER_CLUSTERED);
    auto random = scene.trace(rays, CLUSTRAY_ORDER_RANDOM);
    auto generation = scene.trace(rays, CLUSTRAY_ORDER_GENERATION);
    size_t hits = 0;
    for (size_t i = 0; i < n; ++i) {
        expect(same_hit(clustered[i], random[i]) && same_hit(clustered[i], generation[i]),
               "ray " + std::to_string(i) + " hits the same in every order");
        if (clustered[i].primitive != CLUSTRAY_INVALID_ID) ++hits;
    }
    expect(clustered[n / 2].primitive == CLUSTRAY_INVALID_ID, "NaN ray misses");
    expect(hits > n / 2, "most rays from inside the box hit a wall");
    std::printf("traced %zu rays (%zu hits): clustered == random == generation\n", n, hits);

    // Occlusion agrees with the hits: blocked just past each hit, free well before it.
    std::vector<clustray_ray> past = rays, before = rays;
    for (size_t i = 0; i < n; ++i) {
        if (clustered[i].primitive == CLUSTRAY_INVALID_ID) continue;
        past[i].tfar = clustered[i].t * 1.01f;
        before[i].tfar = clustered[i].t * 0.5f;
    }
    auto occ_past = scene.occluded(past, CLUSTRAY_ORDER_CLUSTERED);
    auto occ_before = scene.occluded(before, CLUSTRAY_ORDER_RANDOM);
    for (size_t i = 0; i < n; ++i) {
        bool hit = clustered[i].primitive != CLUSTRAY_INVALID_ID;
        expect(occ_past[i] == (hit ? 1 : 0), "occluded past hit " + std::to_string(i));
        expect(occ_before[i] == 0, "free before hit " + std::to_string(i));
    }
    std::printf("occlusion agrees with the closest hits\n");

    // Several host threads on one scene at once.
    {
        std::vector<std::thread> threads;
        std::vector<int> good(4, 0);
        for (int t = 0; t < 4; ++t) {
            threads.emplace_back([&, t] {
                try {
                    auto h = scene.trace(rays, t % 2 ? CLUSTRAY_ORDER_RANDOM
                                                     : CLUSTRAY_ORDER_CLUSTERED);
                    bool all = true;
                    for (size_t i = 0; i < n; ++i) all = all && same_hit(h[i], clustered[i]);
                    good[t] = all ? 1 : 0;
                } catch (const std::exception& e) {
                    std::fprintf(stderr, "thread %d: %s\n", t, e.what());
                }
            });
        }
        for (auto& th : threads) th.join();
        for (int t = 0; t < 4; ++t) expect(good[t] == 1, "thread " + std::to_string(t));
        std::printf("4 concurrent host threads agree\n");
    }

    // Render a small image with its light layers.
    clustray_render_options ro;
    check(clustray_render_options_init(&ro), "clustray_render_options_init");
    ro.width = small ? 8 : 64;
    ro.height = small ? 8 : 64;
    ro.spp = small ? 1 : 8;
    ro.max_depth = small ? 2 : 4;
    const size_t px = size_t(ro.width) * ro.height;
    std::vector<float> rgba(px * 4), layers(px * 16), aovs(px * 12);
    expect(clustray_render(scene.get(), &ro, rgba.data(), rgba.size() - 1, nullptr, 0, nullptr,
                           0) == CLUSTRAY_ERROR_BUFFER_TOO_SMALL,
           "a too small buffer is rejected");
    expect(clustray_render(scene.get(), &ro, rgba.data(), rgba.size(), nullptr, 0, aovs.data(),
                           aovs.size() - 1) == CLUSTRAY_ERROR_BUFFER_TOO_SMALL,
           "a too small AOV buffer is rejected");
    // Progress: called from one thread at a time, fractions never decreasing, ending at 1.
    struct Progress {
        std::vector<float> seen;
        std::atomic<int> inside{0};
        bool overlapped = false;
    } prog;
    ro.progress = [](float f, void* user) {
        auto* p = static_cast<Progress*>(user);
        if (p->inside.fetch_add(1) != 0) p->overlapped = true;
        p->seen.push_back(f);
        p->inside.fetch_sub(1);
    };
    ro.progress_user = &prog;
    check(clustray_render(scene.get(), &ro, rgba.data(), rgba.size(), layers.data(),
                          layers.size(), aovs.data(), aovs.size()),
          "clustray_render");
    expect(!prog.seen.empty() && !prog.overlapped, "progress was reported, one call at a time");
    for (size_t i = 1; i < prog.seen.size(); ++i) {
        expect(prog.seen[i] >= prog.seen[i - 1], "progress never decreases");
    }
    expect(prog.seen.back() == 1.0f, "progress ends at 1");
    ro.progress = nullptr;
    // AOVs: means of unit normals where the camera sees the box (unit inside a face), and
    // finite distances.
    size_t hit = 0, unit = 0;
    for (size_t i = 0; i < px; ++i) {
        const float* n = &aovs[4 * (px + i)];
        float depth = aovs[4 * (2 * px + i)];
        expect(std::isfinite(depth) && depth >= 0.0f, "finite depth");
        if (depth > 0.0f) {
            ++hit;
            float len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
            expect(len < 1.0001f, "a mean of unit normals");
            unit += len > 0.999f;
        }
    }
    expect(hit > px / 2 && unit > hit * 3 / 4, "the camera sees the box's faces");
    double sum = 0.0;
    for (size_t i = 0; i < px; ++i) {
        for (int c = 0; c < 3; ++c) {
            float v = rgba[4 * i + c];
            expect(std::isfinite(v) && v >= 0.0f, "finite, non-negative pixel");
            sum += v;
        }
    }
    expect(sum > 0.0, "the image is not black");
    std::printf("rendered %ux%u at %u spp: mean %.4f, %zu progress calls\n", ro.width,
                ro.height, ro.spp, sum / double(3 * px), prog.seen.size());

    // Cancel a long render from a second host thread: it returns CANCELLED promptly and
    // leaves the buffer as it was.
    clustray_render_options big = ro;
    big.width = small ? 16 : 256;
    big.height = small ? 16 : 256;
    big.spp = small ? 4096 : 65536;
    big.max_depth = 8;
    std::atomic<int32_t> cancel{0};
    static_assert(sizeof(std::atomic<int32_t>) == sizeof(int32_t), "lock-free int32");
    big.cancel = reinterpret_cast<const int32_t*>(&cancel);
    std::vector<float> out(size_t(big.width) * big.height * 4, -7.0f);
    auto t0 = std::chrono::steady_clock::now();
    std::thread canceller([&] {
        std::this_thread::sleep_for(std::chrono::milliseconds(small ? 300 : 200));
        cancel.store(1);
    });
    clustray_error e = clustray_render(scene.get(), &big, out.data(), out.size(), nullptr, 0,
                                       nullptr, 0);
    canceller.join();
    double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    expect(e == CLUSTRAY_ERROR_CANCELLED,
           std::string("cancelled render returns CANCELLED, got ") + clustray_error_name(e));
    for (float v : out) expect(v == -7.0f, "a cancelled render writes nothing");
    // The uncancelled render would take minutes; cancelling must take well under a second
    // after the flag (valgrind makes everything ~50x slower, so only bound it loosely there).
    expect(secs < (small ? 60.0 : 5.0), "cancellation is prompt");
    std::printf("cancelled after %.2f s\n", secs);
}

}  // namespace

int main(int argc, char** argv) {
    const char* scene = argc > 1 ? argv[1] : nullptr;
    bool small = argc > 2 && std::strcmp(argv[2], "--small") == 0;
    Scene::leak = argc > 3 && std::strcmp(argv[3], "--leak") == 0;
    try {
        std::printf("clustray %s (ABI %d)\n", clustray_version(), CLUSTRAY_ABI_VERSION);
        check_square(CLUSTRAY_BACKEND_EMBREE, "embree");
        check_square(CLUSTRAY_BACKEND_BVH, "bvh");
        if (scene) check_scene(scene, small);
        std::printf("all checks passed\n");
        return 0;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "host: %s\n", e.what());
        return 1;
    }
}
