// make_cloud: a deterministic procedural cumulus cloud, written by OpenVDB as a FloatGrid
// "density" (GridClass FOG_VOLUME, values in (0,1], active where density > 0, background 0,
// float32, io::File's default compression Blosc + active mask).
//
// Shape: a smooth union of 7 spheres in the unit cube (y up), displaced by 5-octave gradient-noise
// fBm (eroding/puffing the edges), cut by a slightly noisy flat bottom at y ~ 0.25; density ramps
// from 0 at the displaced surface to 1 over 0.035 world units inwards, times a 0.75..1 interior
// noise. Grid: RES^3 voxels, voxel (i,j,k) centred at world ((i+.5)/RES, ...), i.e.
// createLinearTransform(1/RES) then postTranslate(0.5/RES): the cloud lies in world [0,1]^3 and
// index [0,RES-1]^3, the same geometry as the peer's .npy convention (voxel i = [i/n,(i+1)/n)).
// Same seed and RES give the same voxels (no threads, no -ffast-math, no FMA at -std=c++17).
//
//   make_cloud RES OUT.vdb [--seed N] [--sample OUT.csv]
//   (RES 256 gives about 1.0e6 active voxels; 64 about 1.6e4; 512 about 8e6)
// --sample writes a summary read back from OUT.vdb with OpenVDB: the "# key=value" header of
// tools/make_vdb_fixtures.sh's expect files plus sum_values (float64 sum of the float32 values),
// min/max, and every 97th active voxel (sorted by i,j,k) as i,j,k,value lines.
// Build and run with tools/make_cloud.sh. Needs libopenvdb-dev (OpenVDB 10), libtbb-dev, g++.

#include <openvdb/openvdb.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <sys/stat.h>
#include <vector>

using namespace openvdb;

// ------------------------------------------------------------------ improved Perlin noise
struct Noise {
    int p[512];
    explicit Noise(uint64_t seed) {
        uint64_t s = seed * 0x9e3779b97f4a7c15ULL + 0x2545f4914f6cdd1dULL;
        auto next = [&]() {  // xorshift64*
            s ^= s >> 12; s ^= s << 25; s ^= s >> 27;
            return s * 0x2545f4914f6cdd1dULL;
        };
        int perm[256];
        for (int i = 0; i < 256; ++i) perm[i] = i;
        for (int i = 255; i > 0; --i) std::swap(perm[i], perm[int(next() % uint64_t(i + 1))]);
        for (int i = 0; i < 512; ++i) p[i] = perm[i & 255];
    }
    static double fade(double t) { return t * t * t * (t * (t * 6 - 15) + 10); }
    static double lerp(double t, double a, double b) { return a + t * (b - a); }
    static double grad(int h, double x, double y, double z) {
        h &= 15;
        const double u = h < 8 ? x : y, v = h < 4 ? y : (h == 12 || h == 14 ? x : z);
        return ((h & 1) ? -u : u) + ((h & 2) ? -v : v);
    }
    double operator()(double x, double y, double z) const {  // about [-1, 1]
        const double fx = std::floor(x), fy = std::floor(y), fz = std::floor(z);
        const int X = int(fx) & 255, Y = int(fy) & 255, Z = int(fz) & 255;
        x -= fx; y -= fy; z -= fz;
        const double u = fade(x), v = fade(y), w = fade(z);
        const int A = p[X] + Y, AA = p[A] + Z, AB = p[A + 1] + Z, B = p[X + 1] + Y, BA = p[B] + Z, BB = p[B + 1] + Z;
        return lerp(w, lerp(v, lerp(u, grad(p[AA], x, y, z), grad(p[BA], x - 1, y, z)),
                               lerp(u, grad(p[AB], x, y - 1, z), grad(p[BB], x - 1, y - 1, z))),
                       lerp(v, lerp(u, grad(p[AA + 1], x, y, z - 1), grad(p[BA + 1], x - 1, y, z - 1)),
                               lerp(u, grad(p[AB + 1], x, y - 1, z - 1), grad(p[BB + 1], x - 1, y - 1, z - 1))));
    }
    double fbm(double x, double y, double z, int octaves) const {  // sum of amplitudes < 2
        double s = 0, a = 1, f = 1;
        for (int o = 0; o < octaves; ++o, a *= 0.5, f *= 2.0)
            s += a * (*this)(x * f + 17.3 * o, y * f - 9.1 * o, z * f + 3.7 * o);
        return s;
    }
};

struct Sphere { double x, y, z, r; };
static const Sphere kSpheres[] = {
    {0.50, 0.42, 0.50, 0.192},  // main body
    {0.33, 0.37, 0.46, 0.144},
    {0.67, 0.38, 0.54, 0.154},
    {0.47, 0.57, 0.52, 0.134},  // tower
    {0.56, 0.36, 0.33, 0.125},
    {0.43, 0.35, 0.67, 0.125},
    {0.59, 0.51, 0.61, 0.106},
};
static const double kSmooth = 0.06;    // smooth-union radius
static const double kDisp = 0.055;     // fBm displacement amplitude (world)
static const double kFreq = 5.0;       // fBm base frequency (per world unit)
static const double kEdge = 0.035;     // density ramp width (world)
static const double kBottom = 0.25;    // flat bottom height

static double smin(double a, double b, double k) {  // polynomial smooth minimum
    const double h = std::max(k - std::fabs(a - b), 0.0) / k;
    return std::min(a, b) - h * h * k * 0.25;
}
static double shapeSdf(double x, double y, double z) {
    double d = 1e9;
    for (const Sphere& s : kSpheres) {
        const double e = std::sqrt((x - s.x) * (x - s.x) + (y - s.y) * (y - s.y) + (z - s.z) * (z - s.z)) - s.r;
        d = smin(d, e, kSmooth);
    }
    return d;
}

int main(int argc, char** argv) {
    if (argc < 3) {
        std::fprintf(stderr, "usage: make_cloud RES OUT.vdb [--seed N] [--sample OUT.csv]\n");
        return 2;
    }
    const int res = std::atoi(argv[1]);
    const std::string out = argv[2];
    uint64_t seed = 1;
    std::string sample;
    for (int i = 3; i < argc; ++i) {
        std::string a = argv[i];
        if (a == "--seed" && i + 1 < argc) seed = std::strtoull(argv[++i], nullptr, 10);
        else if (a == "--sample" && i + 1 < argc) sample = argv[++i];
        else { std::fprintf(stderr, "make_cloud: unknown argument %s\n", a.c_str()); return 2; }
    }
    if (res < 8 || res > 2048) { std::fprintf(stderr, "make_cloud: RES must be in [8, 2048]\n"); return 2; }
    initialize();
    using clock = std::chrono::steady_clock;
    const auto t0 = clock::now();

    const Noise noise(seed), noise2(seed + 1000);
    FloatGrid::Ptr grid = FloatGrid::create(0.0f);
    grid->setName("density");
    grid->setGridClass(GRID_FOG_VOLUME);
    auto xf = math::Transform::createLinearTransform(1.0 / res);
    xf->postTranslate(Vec3d(0.5 / res));
    grid->setTransform(xf);
    // A transmittance-mode field for `nonexp import --gamma-grid gamma`: exponential (1) in the
    // wisps, going linear (down to 0.15) in the dense core, where a cloud looks most solid.
    FloatGrid::Ptr gamma = FloatGrid::create(1.0f);
    gamma->setName("gamma");
    gamma->setTransform(xf);
    auto gacc = gamma->getAccessor();
    auto acc = grid->getAccessor();
    const double h = 1.0 / res;
    const double reach = kDisp * 2.0;  // |displacement| < kDisp * (sum of fBm amplitudes < 2)
    for (int k = 0; k < res; ++k) {
        const double z = (k + 0.5) * h;
        for (int j = 0; j < res; ++j) {
            const double y = (j + 0.5) * h;
            if (y < kBottom - 0.02) continue;
            for (int i = 0; i < res; ++i) {
                const double x = (i + 0.5) * h;
                const double s = shapeSdf(x, y, z);
                if (s > reach) continue;
                double d = s + kDisp * noise.fbm(x * kFreq, y * kFreq, z * kFreq, 5);
                // flat-ish bottom: a half-space y > bottom, a little wavy, with weaker erosion
                const double bottom = kBottom + 0.008 * noise2(x * 8.0, 0.5, z * 8.0);
                d = std::max(d, bottom - y);
                if (d >= 0.0) continue;
                double dens = std::min(1.0, -d / kEdge);
                dens *= 0.875 + 0.125 * std::max(-1.0, std::min(1.0, noise2.fbm(x * 14.0, y * 14.0, z * 14.0, 3)));
                const float v = float(std::min(1.0, dens));
                if (v > 0.0f) {
                    acc.setValueOn(Coord(i, j, k), v);
                    const double core = std::max(0.0, std::min(1.0, (double(v) - 0.5) / 0.5));
                    gacc.setValueOn(Coord(i, j, k), float(1.0 - 0.85 * core));
                }
            }
        }
    }
    const double genS = std::chrono::duration<double>(clock::now() - t0).count();
    const auto t1 = clock::now();
    {
        io::File f(out);
        f.write(GridPtrVec{grid, gamma});  // default compression: Blosc + active mask
        f.close();
    }
    const double writeS = std::chrono::duration<double>(clock::now() - t1).count();
    struct stat st;
    stat(out.c_str(), &st);
    CoordBBox bb;
    grid->tree().evalActiveVoxelBoundingBox(bb);
    float mn = 2, mx = -1;
    for (auto it = grid->cbeginValueOn(); it; ++it) { mn = std::min(mn, *it); mx = std::max(mx, *it); }
    std::printf("cloud: res=%d seed=%llu file=%s active_voxels=%llu leaves=%llu index_bbox=%d,%d,%d,%d,%d,%d "
                "density_min=%.6g density_max=%.6g file_bytes=%lld generate_s=%.3f write_s=%.3f\n",
                res, (unsigned long long)seed, out.c_str(), (unsigned long long)grid->activeVoxelCount(),
                (unsigned long long)grid->tree().leafCount(), bb.min().x(), bb.min().y(), bb.min().z(),
                bb.max().x(), bb.max().y(), bb.max().z(), double(mn), double(mx), (long long)st.st_size, genS, writeS);

    if (!sample.empty()) {  // summary read back from the file with OpenVDB
        io::File f(out);
        f.open(false);
        FloatGrid::Ptr g = gridPtrCast<FloatGrid>(f.readGrid("density"));
        f.close();
        struct V { Coord c; float v; };
        std::vector<V> vox;
        for (auto it = g->cbeginValueOn(); it; ++it) vox.push_back({it.getCoord(), *it});
        std::sort(vox.begin(), vox.end(), [](const V& a, const V& b) {
            if (a.c.x() != b.c.x()) return a.c.x() < b.c.x();
            if (a.c.y() != b.c.y()) return a.c.y() < b.c.y();
            return a.c.z() < b.c.z();
        });
        double sum = 0;
        float smn = 2, smx = -1;
        for (auto& v : vox) { sum += double(v.v); smn = std::min(smn, v.v); smx = std::max(smx, v.v); }
        CoordBBox b2;
        g->tree().evalActiveVoxelBoundingBox(b2);
        const Vec3d t = g->transform().indexToWorld(Coord(0, 0, 0));
        FILE* s = std::fopen(sample.c_str(), "w");
        std::fprintf(s, "# source=%s (make_cloud res=%d seed=%llu, read back with openvdb::io::File::readGrid)\n",
                     out.substr(out.find_last_of('/') + 1).c_str(), res, (unsigned long long)seed);
        std::fprintf(s, "# grid=density\n# class=%s\n# value_type=%s\n# map_type=%s\n",
                     GridBase::gridClassToString(g->getGridClass()).c_str(), g->valueType().c_str(),
                     g->transform().mapType().c_str());
        std::fprintf(s, "# voxel_size=%.17g\n# translation=%.17g,%.17g,%.17g\n# index_to_world_000=%.17g,%.17g,%.17g\n",
                     g->voxelSize()[0], t[0], t[1], t[2], t[0], t[1], t[2]);
        std::fprintf(s, "# active_voxel_count=%llu\n# index_bbox=%d,%d,%d,%d,%d,%d\n# background=%.9g\n",
                     (unsigned long long)g->activeVoxelCount(), b2.min().x(), b2.min().y(), b2.min().z(),
                     b2.max().x(), b2.max().y(), b2.max().z(), double(g->background()));
        std::fprintf(s, "# leaf_count=%llu\n# tile_lines=0\n# sum_values=%.17g\n# min_value=%.9g\n# max_value=%.9g\n",
                     (unsigned long long)g->tree().leafCount(), sum, double(smn), double(smx));
        std::fprintf(s, "# sample=every 97th active voxel in (i,j,k) order, starting with the first\n");
        for (size_t n = 0; n < vox.size(); n += 97)
            std::fprintf(s, "%d,%d,%d,%.9g\n", vox[n].c.x(), vox[n].c.y(), vox[n].c.z(), double(vox[n].v));
        std::fclose(s);
        std::printf("sample: %s (%zu lines, sum_values=%.17g)\n", sample.c_str(), (vox.size() + 96) / 97, sum);
    }
    return 0;
}
