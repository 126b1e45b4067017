// vdb_fixtures: writes the small OpenVDB test files in grid/tests/fixtures/vdb/ with OpenVDB's
// own writer (openvdb::io::File), and next to each valid one a golden dump NAME[.GRID].expect.csv
// made by reading the written file back with OpenVDB (so the dump is what OpenVDB itself reads,
// e.g. half-rounded values for fog_half.vdb). Bad inputs get NAME.why.txt instead.
//
// Build and run through tools/make_vdb_fixtures.sh (it documents the CSV format), or by hand:
//   g++ -O1 -std=c++17 tools/vdb_fixtures.cpp -o target/vdb_fixtures/vdb_fixtures
//       -lopenvdb -lImath -ltbb -lpthread        (one command line)
//   target/vdb_fixtures/vdb_fixtures grid/tests/fixtures/vdb
// Needs Debian 12's libopenvdb-dev (OpenVDB 10.0.1), libtbb-dev, libblosc-dev, libboost-dev.
// Everything is deterministic except the 36-byte UUID OpenVDB puts in every file header.

#include <openvdb/openvdb.h>
#include <openvdb/io/Compression.h>
#include <openvdb/tools/LevelSetSphere.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <map>
#include <string>
#include <vector>

using namespace openvdb;

static std::string gOut;

static void die(const std::string& m) {
    std::fprintf(stderr, "vdb_fixtures: %s\n", m.c_str());
    std::exit(1);
}

// ------------------------------------------------------------------ deterministic hashing
static uint64_t mix(uint64_t x) {  // splitmix64 finaliser
    x += 0x9e3779b97f4a7c15ULL;
    x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
    x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
    return x ^ (x >> 31);
}
static double hash01(int i, int j, int k, uint64_t salt) {
    uint64_t h = mix(uint64_t(uint32_t(i)) ^ mix(uint64_t(uint32_t(j)) ^ mix(uint64_t(uint32_t(k)) ^ mix(salt))));
    return double(h >> 11) * (1.0 / 9007199254740992.0);  // [0,1)
}

// ------------------------------------------------------------------ common transform
static math::Transform::Ptr fogTransform() {
    auto xf = math::Transform::createLinearTransform(0.05);
    xf->postTranslate(Vec3d(1.5, -2.0, 0.25));
    return xf;
}

// ------------------------------------------------------------------ writing
static void writeFile(const std::string& name, const GridPtrVec& grids, uint32_t compression) {
    io::File f(gOut + "/" + name);
    f.setCompression(compression);
    f.write(grids);
    f.close();
}
static void writeFile(const std::string& name, GridBase::Ptr grid,
                      uint32_t compression = io::COMPRESS_BLOSC | io::COMPRESS_ACTIVE_MASK) {
    GridPtrVec v{grid};
    writeFile(name, v, compression);
}
static void writeText(const std::string& name, const std::string& text) {
    FILE* f = std::fopen((gOut + "/" + name).c_str(), "w");
    if (!f) die("cannot write " + name);
    std::fputs(text.c_str(), f);
    if (text.empty() || text.back() != '\n') std::fputc('\n', f);
    std::fclose(f);
}
static std::string compressionName(uint32_t c) {
    if (c == io::COMPRESS_NONE) return "none";
    std::string s;
    auto add = [&](const char* n) { if (!s.empty()) s += "+"; s += n; };
    if (c & io::COMPRESS_BLOSC) add("blosc");
    if (c & io::COMPRESS_ZIP) add("zip");
    if (c & io::COMPRESS_ACTIVE_MASK) add("active_mask");
    return s;
}

// ------------------------------------------------------------------ golden dump (read back)
static std::string fmtVal(float v) { char b[64]; std::snprintf(b, sizeof b, "%.9g", double(v)); return b; }
static std::string fmtVal(double v) { char b[64]; std::snprintf(b, sizeof b, "%.17g", v); return b; }
static std::string fmt17(double v) { char b[64]; std::snprintf(b, sizeof b, "%.17g", v); return b; }

template <typename GridT>
static void dumpTyped(const std::string& file, const std::string& gridName, typename GridT::Ptr g,
                      const std::string& compressionDesc, const std::string& outName) {
    using ValueT = typename GridT::ValueType;
    using LeafT = typename GridT::TreeType::LeafNodeType;
    const auto& xf = g->transform();
    const Vec3d vs = g->voxelSize();
    const Vec3d t0 = xf.indexToWorld(Coord(0, 0, 0));
    const Vec3d trans = xf.baseMap()->getAffineMap()->getMat4().getTranslation();
    CoordBBox bb;
    g->tree().evalActiveVoxelBoundingBox(bb);

    // Per-leaf inactive-value case, exactly as OpenVDB's writer classifies it (io::MaskCompress)
    // when COMPRESS_ACTIVE_MASK is on; informational (which decoder paths the file exercises).
    std::map<int, int> cases;
    for (auto it = g->tree().cbeginLeaf(); it; ++it) {
        const LeafT& leaf = *it;
        typename LeafT::NodeMaskType noChildren;
        io::MaskCompress<ValueT, typename LeafT::NodeMaskType> mc(
            leaf.getValueMask(), noChildren, leaf.buffer().data(), g->background());
        cases[int(mc.metadata)]++;
    }

    struct Vox { Coord c; ValueT v; };
    struct Tile { Coord c; int dim; ValueT v; };
    std::vector<Vox> vox;
    std::vector<Tile> tiles;
    for (auto it = g->tree().cbeginValueOn(); it; ++it) {
        if (it.isVoxelValue()) {
            vox.push_back({it.getCoord(), *it});
        } else {
            CoordBBox tb;
            it.getBoundingBox(tb);
            tiles.push_back({tb.min(), int(tb.dim().x()), *it});
        }
    }
    auto lessC = [](const Coord& a, const Coord& b) {
        if (a.x() != b.x()) return a.x() < b.x();
        if (a.y() != b.y()) return a.y() < b.y();
        return a.z() < b.z();
    };
    std::sort(vox.begin(), vox.end(), [&](const Vox& a, const Vox& b) { return lessC(a.c, b.c); });
    std::sort(tiles.begin(), tiles.end(), [&](const Tile& a, const Tile& b) { return lessC(a.c, b.c); });

    FILE* f = std::fopen((gOut + "/" + outName).c_str(), "w");
    if (!f) die("cannot write " + outName);
    std::fprintf(f, "# source=%s (written by OpenVDB %s, read back with openvdb::io::File::readGrid)\n",
                 file.c_str(), OPENVDB_LIBRARY_VERSION_STRING);
    std::fprintf(f, "# grid=%s\n", gridName.c_str());
    std::fprintf(f, "# class=%s\n", GridBase::gridClassToString(g->getGridClass()).c_str());
    std::fprintf(f, "# value_type=%s\n", g->valueType().c_str());
    std::fprintf(f, "# save_float_as_half=%d\n", g->saveFloatAsHalf() ? 1 : 0);
    std::fprintf(f, "# file_compression=%s\n", compressionDesc.c_str());
    std::fprintf(f, "# map_type=%s\n", xf.mapType().c_str());
    std::fprintf(f, "# voxel_size=%s\n", fmt17(vs[0]).c_str());
    std::fprintf(f, "# translation=%s,%s,%s\n", fmt17(trans[0]).c_str(), fmt17(trans[1]).c_str(), fmt17(trans[2]).c_str());
    std::fprintf(f, "# index_to_world_000=%s,%s,%s\n", fmt17(t0[0]).c_str(), fmt17(t0[1]).c_str(), fmt17(t0[2]).c_str());
    std::fprintf(f, "# active_voxel_count=%llu\n", (unsigned long long)g->activeVoxelCount());
    std::fprintf(f, "# index_bbox=%d,%d,%d,%d,%d,%d\n", bb.min().x(), bb.min().y(), bb.min().z(),
                 bb.max().x(), bb.max().y(), bb.max().z());
    std::fprintf(f, "# background=%s\n", fmtVal(g->background()).c_str());
    std::fprintf(f, "# leaf_count=%llu\n", (unsigned long long)g->tree().leafCount());
    std::fprintf(f, "# leaf_voxel_lines=%zu\n", vox.size());
    std::fprintf(f, "# tile_lines=%zu\n", tiles.size());
    std::string cs;
    for (auto& kv : cases) cs += (cs.empty() ? "" : ";") + std::to_string(kv.first) + ":" + std::to_string(kv.second);
    std::fprintf(f, "# leaf_inactive_cases=%s\n", cs.c_str());
    for (auto& t : tiles)
        std::fprintf(f, "tile,%d,%d,%d,%d,%s\n", t.c.x(), t.c.y(), t.c.z(), t.dim, fmtVal(t.v).c_str());
    for (auto& v : vox) std::fprintf(f, "%d,%d,%d,%s\n", v.c.x(), v.c.y(), v.c.z(), fmtVal(v.v).c_str());
    std::fclose(f);
    std::printf("  %-34s %zu voxel lines, %zu tile lines, active=%llu\n", outName.c_str(), vox.size(),
                tiles.size(), (unsigned long long)g->activeVoxelCount());
}

static GridBase::Ptr readBack(const std::string& file, const std::string& gridName) {
    io::File f(gOut + "/" + file);
    f.open(/*delayLoad=*/false);
    GridBase::Ptr g = f.readGrid(gridName);
    f.close();
    return g;
}

static void dump(const std::string& file, const std::string& gridName, const std::string& compressionDesc,
                 const std::string& outName) {
    GridBase::Ptr g = readBack(file, gridName);
    if (auto fg = gridPtrCast<FloatGrid>(g)) dumpTyped<FloatGrid>(file, gridName, fg, compressionDesc, outName);
    else if (auto dg = gridPtrCast<DoubleGrid>(g)) dumpTyped<DoubleGrid>(file, gridName, dg, compressionDesc, outName);
    else die("dump: unsupported grid type " + g->valueType());
}

// Read back and check that every active value and the topology equal the in-memory grid.
static void checkRoundTrip(const std::string& file, const FloatGrid& mem) {
    auto g = gridPtrCast<FloatGrid>(readBack(file, mem.getName()));
    if (!g) die(file + ": read back failed");
    if (g->activeVoxelCount() != mem.activeVoxelCount()) die(file + ": active count differs after read back");
    if (!g->tree().hasSameTopology(mem.tree())) die(file + ": topology differs after read back");
    auto acc = g->getConstAccessor();
    for (auto it = mem.cbeginValueAll(); it; ++it) {
        const float a = *it, b = acc.getValue(it.getCoord());
        if (!(a == b || (std::isnan(a) && std::isnan(b)))) die(file + ": value differs after read back");
    }
}

// ------------------------------------------------------------------ grids
// The fog grid: three clusters over x in [-153,-2] (span 152 > 128, two lower internal nodes),
// all coordinates negative (one upper internal node keeps the files small; tiles.vdb and
// double.vdb straddle zero); inactive voxels inside active leaves hold nonzero values in 4 of the
// 5 leaf "modes", chosen so that OpenVDB's writer uses each inactive-value encoding that a zero
// background allows (see leaf_inactive_cases in the dump); plus an inactive 8^3 tile holding 0.5
// in a lower internal node (must be ignored, like every inactive value).
static FloatGrid::Ptr makeFog() {
    FloatGrid::Ptr g = FloatGrid::create(0.0f);
    g->setName("density");
    g->setGridClass(GRID_FOG_VOLUME);
    g->setTransform(fogTransform());
    auto acc = g->getAccessor();
    // Cluster A: a ball of radius 3.7 around (-150,-20,-12), values fall off with radius.
    for (int i = -155; i <= -145; ++i)
        for (int j = -25; j <= -15; ++j)
            for (int k = -17; k <= -7; ++k) {
                const double r = std::sqrt(double((i + 150) * (i + 150) + (j + 20) * (j + 20) + (k + 12) * (k + 12)));
                if (r > 3.7) continue;
                const double v = (1.0 - r / 4.2) * (0.5 + 0.5 * hash01(i, j, k, 1));
                acc.setValueOn(Coord(i, j, k), float(v));
            }
    // Cluster B: a porous 10x6x6 box across leaf boundaries (x -45..-36, y -11..-6, z -18..-13).
    for (int i = -45; i <= -36; ++i)
        for (int j = -11; j <= -6; ++j)
            for (int k = -18; k <= -13; ++k) {
                const double h = hash01(i, j, k, 2);
                if (h < 0.35) continue;  // hole
                acc.setValueOn(Coord(i, j, k), float(0.02 + 1.5 * hash01(i, j, k, 3)));
            }
    // Cluster C: a thin diagonal streak from (-31,-40,-8) to (-2,-11,-37).
    for (int s = 0; s < 30; ++s) {
        const int i = -31 + s, j = -40 + s, k = -8 - s;
        acc.setValueOn(Coord(i, j, k), float(0.1 + 0.03 * s));
        acc.setValueOn(Coord(i, j + 1, k), float(0.9 - 0.02 * s));
    }
    // Inactive voxels with nonzero values, per leaf (leaf order is deterministic).
    int leafNo = 0;
    for (auto lit = g->tree().beginLeaf(); lit; ++lit, ++leafNo) {
        // modes 0-3 cycle; mode 4 (every inactive value different) only in leaves 4 and 9 (2 KB each)
        const int mode = (leafNo == 4 || leafNo == 9) ? 4 : leafNo % 4;
        int n = 0;
        for (auto it = lit->beginValueOff(); it; ++it, ++n) {
            const Coord c = it.getCoord();
            switch (mode) {
                case 0: break;                                   // all inactive = background 0
                case 1: it.setValue(0.25f); break;               // one non-bg inactive value
                case 2: if (n % 3 == 0) it.setValue(0.25f); break;  // bg + one other value (mask)
                case 3: it.setValue(n % 2 ? 0.25f : 0.75f); break;  // two non-bg values (mask)
                case 4: it.setValue(float(0.001 * (1 + (n % 97)) + hash01(c.x(), c.y(), c.z(), 4))); break;  // all vals
            }
        }
    }
    // An inactive 8^3 tile with value 0.5 inside a lower internal node (ignored by active-only readers).
    g->tree().fill(CoordBBox(Coord(-64, -64, -64), Coord(-57, -57, -57)), 0.5f, /*active=*/false);
    return g;
}

int main(int argc, char** argv) {
    if (argc != 2) {
        std::fprintf(stderr, "usage: vdb_fixtures OUT_DIR\n");
        return 2;
    }
    gOut = argv[1];
    initialize();
    if (!io::Archive::hasBloscCompression()) die("this OpenVDB has no Blosc");
    const uint32_t BLOSC = io::COMPRESS_BLOSC | io::COMPRESS_ACTIVE_MASK;  // io::File's default

    // ---- fog grid, four compressions + half
    FloatGrid::Ptr fog = makeFog();
    std::printf("fog: active=%llu leaves=%llu\n", (unsigned long long)fog->activeVoxelCount(),
                (unsigned long long)fog->tree().leafCount());
    struct { const char* name; uint32_t c; } comps[] = {
        {"fog_blosc.vdb", BLOSC},
        {"fog_zip.vdb", io::COMPRESS_ZIP | io::COMPRESS_ACTIVE_MASK},
        {"fog_none.vdb", io::COMPRESS_NONE},
        {"fog_mask.vdb", io::COMPRESS_ACTIVE_MASK},
    };
    for (auto& c : comps) {
        writeFile(c.name, fog, c.c);
        checkRoundTrip(c.name, *fog);
        std::string base(c.name);
        base = base.substr(0, base.size() - 4);
        dump(c.name, "density", compressionName(c.c), base + ".expect.csv");
    }
    {
        FloatGrid::Ptr h = fog->deepCopy();
        h->setSaveFloatAsHalf(true);
        writeFile("fog_half.vdb", h, BLOSC);
        dump("fog_half.vdb", "density", compressionName(BLOSC), "fog_half.expect.csv");
    }
    // Same voxels, no grid class (unknown), as many non-Houdini writers produce.
    {
        FloatGrid::Ptr u = fog->deepCopy();
        u->setGridClass(GRID_UNKNOWN);
        writeFile("fog_noclass.vdb", u, BLOSC);
        dump("fog_noclass.vdb", "density", compressionName(BLOSC), "fog_noclass.expect.csv");
    }
    // Nonzero background 0.5: inactive values 0.5 / -0.5 give the two encodings a zero background
    // cannot (NO_MASK_AND_MINUS_BG, MASK_AND_NO_INACTIVE_VALS). Active voxels = fog's.
    {
        FloatGrid::Ptr b = FloatGrid::create(0.5f);
        b->setName("density");
        b->setGridClass(GRID_FOG_VOLUME);
        b->setTransform(fogTransform());
        for (auto it = fog->cbeginValueOn(); it; ++it)
            if (it.isVoxelValue()) b->tree().setValueOn(it.getCoord(), *it);
        int leafNo = 0;
        for (auto lit = b->tree().beginLeaf(); lit; ++lit, ++leafNo) {
            int n = 0;
            for (auto it = lit->beginValueOff(); it; ++it, ++n) {
                if (leafNo % 3 == 1) it.setValue(-0.5f);                  // all -bg
                else if (leafNo % 3 == 2 && n % 2) it.setValue(-0.5f);    // mask between bg, -bg
            }
        }
        writeFile("fog_bg.vdb", b, BLOSC);
        checkRoundTrip("fog_bg.vdb", *b);
        dump("fog_bg.vdb", "density", compressionName(BLOSC), "fog_bg.expect.csv");
    }

    // ---- tiles: leaves + 8^3 tiles in lower internal nodes + one 128^3 tile in an upper node
    {
        FloatGrid::Ptr g = FloatGrid::create(0.0f);
        g->setName("density");
        g->setGridClass(GRID_FOG_VOLUME);
        g->setTransform(fogTransform());
        auto& t = g->tree();
        t.fill(CoordBBox(Coord(-16, 0, 0), Coord(-1, 15, 15)), 0.5f, true);    // 16^3: eight 8^3 tiles
        t.fill(CoordBBox(Coord(24, 0, 8), Coord(31, 7, 15)), 0.125f, true);   // one lone 8^3 tile
        t.fill(CoordBBox(Coord(128, 0, 0), Coord(255, 127, 127)), 0.0625f, true);  // a 128^3 tile
        auto acc = g->getAccessor();
        for (int i = 0; i < 8; ++i)          // ordinary leaf voxels, adjacent to the 16^3 tile block
            for (int j = 0; j < 16; j += 3)
                for (int k = 0; k < 16; k += 2)
                    acc.setValueOn(Coord(i, j, k), float(0.2 + 0.01 * (i + j + k)));
        for (int s = 0; s < 12; ++s)         // and some voxels in the leaf next to the 128^3 tile
            acc.setValueOn(Coord(120 + (s % 8), s, 3 * s), float(1.0 + 0.25 * s));
        writeFile("tiles.vdb", g, BLOSC);
        checkRoundTrip("tiles.vdb", *g);
        dump("tiles.vdb", "density", compressionName(BLOSC), "tiles.expect.csv");
    }

    // ---- gamma: density (= fog) + gamma on a different topology, background 1
    {
        FloatGrid::Ptr gam = FloatGrid::create(1.0f);
        gam->setName("gamma");
        gam->setGridClass(GRID_UNKNOWN);
        gam->setTransform(fogTransform());
        auto acc = gam->getAccessor();
        for (auto it = fog->cbeginValueOn(); it; ++it) {
            if (!it.isVoxelValue()) continue;
            const Coord c = it.getCoord();
            if (c.x() >= -31) continue;  // cluster C: no gamma leaves at all -> background 1
            const double h = hash01(c.x(), c.y(), c.z(), 5);
            if (h < 0.70) {
                double v = hash01(c.x(), c.y(), c.z(), 6);
                if (h < 0.02) v = 0.0;
                else if (h < 0.04) v = 1.0;
                acc.setValueOn(c, float(v));
            } else if (h < 0.85) {
                acc.setValueOff(c, 1.0f);  // explicitly inactive, value = background
            }  // else: not set (inactive background inside or outside a leaf)
        }
        for (int s = 0; s < 20; ++s)  // gamma active where density is not: must be ignored
            acc.setValueOn(Coord(-100 + s, -60, -60), 0.3f);
        GridPtrVec v{fog, gam};
        writeFile("gamma.vdb", v, BLOSC);
        dump("gamma.vdb", "density", compressionName(BLOSC), "gamma.density.expect.csv");
        dump("gamma.vdb", "gamma", compressionName(BLOSC), "gamma.gamma.expect.csv");
        // Pairs: every active density voxel with OpenVDB's gamma accessor value there.
        auto d = gridPtrCast<FloatGrid>(readBack("gamma.vdb", "density"));
        auto gm = gridPtrCast<FloatGrid>(readBack("gamma.vdb", "gamma"));
        struct P { Coord c; float d, g; bool on; };
        std::vector<P> ps;
        auto ga = gm->getConstAccessor();
        for (auto it = d->cbeginValueOn(); it; ++it)
            ps.push_back({it.getCoord(), *it, ga.getValue(it.getCoord()), ga.isValueOn(it.getCoord())});
        std::sort(ps.begin(), ps.end(), [](const P& a, const P& b) {
            if (a.c.x() != b.c.x()) return a.c.x() < b.c.x();
            if (a.c.y() != b.c.y()) return a.c.y() < b.c.y();
            return a.c.z() < b.c.z();
        });
        FILE* f = std::fopen((gOut + "/gamma.pairs.expect.csv").c_str(), "w");
        std::fprintf(f, "# source=gamma.vdb: every active voxel of grid density with gamma = OpenVDB's\n"
                        "# gamma accessor getValue(ijk) there (the background 1 where gamma is inactive;\n"
                        "# every inactive gamma value stored in the file is 1) and gamma_active = isValueOn\n");
        std::fprintf(f, "# active_voxel_count=%zu\n", ps.size());
        std::fprintf(f, "# columns=i,j,k,density,gamma,gamma_active\n");
        size_t on = 0;
        for (auto& p : ps) {
            on += p.on;
            std::fprintf(f, "%d,%d,%d,%s,%s,%d\n", p.c.x(), p.c.y(), p.c.z(), fmtVal(p.d).c_str(),
                         fmtVal(p.g).c_str(), p.on ? 1 : 0);
        }
        std::fclose(f);
        std::printf("  gamma.pairs.expect.csv             %zu pairs, %zu with gamma active\n", ps.size(), on);
    }

    // ---- multi: temperature, vel (Vec3S), density (in that order: density is not the first grid)
    {
        FloatGrid::Ptr temp = FloatGrid::create(0.0f);
        temp->setName("temperature");
        temp->setTransform(fogTransform());
        Vec3SGrid::Ptr vel = Vec3SGrid::create(Vec3s(0.0f));
        vel->setName("vel");
        vel->setTransform(fogTransform());
        vel->setVectorType(VEC_CONTRAVARIANT_RELATIVE);
        FloatGrid::Ptr den = FloatGrid::create(0.0f);
        den->setName("density");
        den->setGridClass(GRID_FOG_VOLUME);
        den->setTransform(fogTransform());
        auto ta = temp->getAccessor();
        auto va = vel->getAccessor();
        auto da = den->getAccessor();
        for (int i = 0; i < 16; ++i)
            for (int j = 0; j < 6; ++j)
                for (int k = 0; k < 6; ++k) {
                    const Coord c(i, j, k);
                    da.setValueOn(c, float(0.1 + 0.8 * hash01(i, j, k, 7)));
                    if ((i + j + k) % 2 == 0) ta.setValueOn(c, float(300.0 + 50.0 * hash01(i, j, k, 8)));
                    va.setValueOn(c, Vec3s(float(i), float(j), float(k)) * 0.1f);
                }
        GridPtrVec v{temp, vel, den};
        writeFile("multi.vdb", v, BLOSC);
        dump("multi.vdb", "density", compressionName(BLOSC), "multi.density.expect.csv");
        dump("multi.vdb", "temperature", compressionName(BLOSC), "multi.temperature.expect.csv");
        writeText("multi.why.txt",
                  "multi.vdb: three grids in this order: temperature (FloatGrid, class unknown), vel (Vec3SGrid, "
                  "VEC_CONTRAVARIANT_RELATIVE), density (FloatGrid, fog volume); all with the fog transform. "
                  "Valid for --grid density (the default) and --grid temperature; --grid vel is a Vec3S grid "
                  "(no expect file); any other name is absent.");
    }

    // ---- double: a valid DoubleGrid fog
    {
        DoubleGrid::Ptr g = DoubleGrid::create(0.0);
        g->setName("density");
        g->setGridClass(GRID_FOG_VOLUME);
        g->setTransform(fogTransform());
        auto acc = g->getAccessor();
        for (int i = -5; i < 5; ++i)  // straddles x = 0: two upper internal nodes
            for (int j = 0; j < 10; ++j)
                for (int k = 0; k < 4; ++k)
                    if (hash01(i, j, k, 9) > 0.3) acc.setValueOn(Coord(i, j, k), 0.1 + hash01(i, j, k, 10) / 3.0);
        writeFile("double.vdb", g, BLOSC);
        dump("double.vdb", "density", compressionName(BLOSC), "double.expect.csv");
        writeText("double.why.txt",
                  "double.vdb: a DoubleGrid (value type double, 8-byte values) fog volume named density, fog "
                  "transform, Blosc. A valid input if the reader accepts doubles; expect values are printed %.17g.");
    }

    // ---- bad inputs
    auto smallFog = [](const std::string& name, math::Transform::Ptr xf) {
        FloatGrid::Ptr g = FloatGrid::create(0.0f);
        g->setName(name);
        g->setGridClass(GRID_FOG_VOLUME);
        g->setTransform(xf);
        auto acc = g->getAccessor();
        for (int i = 0; i < 4; ++i)
            for (int j = 0; j < 4; ++j)
                for (int k = 0; k < 4; ++k) acc.setValueOn(Coord(i, j, k), float(0.25 + 0.05 * (i + j + k)));
        return g;
    };
    {
        auto xf = math::Transform::createLinearTransform(1.0);
        xf->preScale(Vec3d(0.1, 0.2, 0.1));
        auto g = smallFog("density", xf);
        writeFile("nonuniform.vdb", g);
        writeText("nonuniform.why.txt", "nonuniform.vdb: fog grid density, 64 active voxels, transform map " +
                  g->transform().mapType() + " with voxel size (0.1, 0.2, 0.1): non-uniform scale.");
    }
    {
        auto xf = math::Transform::createLinearTransform(0.05);
        xf->postRotate(0.5, math::Y_AXIS);
        xf->postTranslate(Vec3d(1.5, -2.0, 0.25));
        auto g = smallFog("density", xf);
        writeFile("rotated.vdb", g);
        writeText("rotated.why.txt", "rotated.vdb: fog grid density, 64 active voxels, transform map " +
                  g->transform().mapType() + ": uniform scale 0.05, then a rotation of 0.5 rad about Y, then "
                  "translation (1.5,-2,0.25) (voxel size is uniform, but the axes are rotated).");
    }
    {
        Vec3SGrid::Ptr g = Vec3SGrid::create(Vec3s(0.0f));
        g->setName("density");
        g->setTransform(fogTransform());
        for (int i = 0; i < 4; ++i) g->tree().setValueOn(Coord(i, 0, 0), Vec3s(0.5f, 0.25f, float(i)));
        writeFile("vec3.vdb", g);
        writeText("vec3.why.txt", "vec3.vdb: one grid named density of type " + g->type() +
                  " (value type vec3s, three floats per voxel), 4 active voxels.");
    }
    {
        Int32Grid::Ptr g = Int32Grid::create(0);
        g->setName("density");
        g->setTransform(fogTransform());
        for (int i = 0; i < 4; ++i) g->tree().setValueOn(Coord(i, 1, 2), i + 1);
        writeFile("int.vdb", g);
        writeText("int.why.txt", "int.vdb: one grid named density of type " + g->type() +
                  " (value type int32), 4 active voxels with values 1..4.");
    }
    {
        auto g = tools::createLevelSetSphere<FloatGrid>(/*radius=*/0.25f, Vec3f(0.5f), /*voxelSize=*/0.05f,
                                                         /*halfWidth=*/3.0f);
        g->setName("density");
        writeFile("levelset.vdb", g);
        char b[400];
        std::snprintf(b, sizeof b, "levelset.vdb: grid density of class %s: a narrow-band sphere from "
                      "tools::createLevelSetSphere (radius 5 voxels, voxel size 0.05, centre index (10,10,10), half width 3), %llu active "
                      "voxels holding signed distances (negative inside), background %.9g.",
                      GridBase::gridClassToString(g->getGridClass()).c_str(),
                      (unsigned long long)g->activeVoxelCount(), double(g->background()));
        writeText("levelset.why.txt", b);
    }
    {
        auto g = smallFog("density", fogTransform());
        g->tree().setValueOn(Coord(1, 2, 3), std::numeric_limits<float>::quiet_NaN());
        writeFile("nan.vdb", g);
        writeText("nan.why.txt", "nan.vdb: fog grid density, 64 active voxels of which voxel (1,2,3) is a quiet NaN.");
    }
    {
        auto g = smallFog("density", fogTransform());
        g->tree().setValueOn(Coord(1, 2, 3), std::numeric_limits<float>::infinity());
        writeFile("inf.vdb", g);
        writeText("inf.why.txt", "inf.vdb: fog grid density, 64 active voxels of which voxel (1,2,3) is +infinity.");
    }
    {
        auto g = smallFog("density", fogTransform());
        g->tree().setValueOn(Coord(2, 0, 1), -0.5f);
        writeFile("negative.vdb", g);
        writeText("negative.why.txt", "negative.vdb: fog grid density, 64 active voxels of which voxel (2,0,1) is -0.5.");
    }
    {
        FloatGrid::Ptr g = FloatGrid::create(0.0f);
        g->setName("density");
        g->setGridClass(GRID_FOG_VOLUME);
        g->setTransform(fogTransform());
        g->tree().fill(CoordBBox(Coord(0), Coord(4095)), 0.5f, true);
        g->tree().setValueOn(Coord(-3, 0, 0), 0.75f);
        writeFile("huge.vdb", g);
        char b[300];
        std::snprintf(b, sizeof b, "huge.vdb: fog grid density with one active ROOT-level tile (value 0.5) covering "
                      "index [0,4095]^3 plus one voxel (-3,0,0)=0.75: %llu active voxels, %llu active tiles.",
                      (unsigned long long)g->activeVoxelCount(), (unsigned long long)g->tree().activeTileCount());
        writeText("huge.why.txt", b);
    }
    {
        FloatGrid::Ptr g = FloatGrid::create(0.0f);
        g->setName("density");
        g->setGridClass(GRID_FOG_VOLUME);
        g->setTransform(fogTransform());
        g->tree().setValueOn(Coord(0, 0, 0), 0.5f);
        g->tree().setValueOn(Coord(10000, 0, 0), 0.5f);
        writeFile("huge_sparse.vdb", g);
        writeText("huge_sparse.why.txt", "huge_sparse.vdb: fog grid density with two active voxels (0,0,0) and "
                  "(10000,0,0), value 0.5: index bbox 10001 x 1 x 1, larger than a 2048 resolution limit.");
    }
    {
        FloatGrid::Ptr g = FloatGrid::create(0.0f);
        g->setName("density");
        g->setGridClass(GRID_FOG_VOLUME);
        g->setTransform(fogTransform());
        writeFile("empty.vdb", g);
        writeText("empty.why.txt", "empty.vdb: fog grid density with no active voxels (empty tree, background 0).");
    }
    return 0;
}
