// nvdb_dump: what NanoVDB itself reads from a .nvdb file, as text, for checking `nonexp export
// --nanovdb` against the grid it came from (grid/tests/nanovdb.rs) and for looking at a file.
//
// Build and run: tools/nvdb_dump.sh FILE.nvdb...   (g++ -O1 -std=c++17 -I/usr/include; NanoVDB
// is header-only: apt-get install libnanovdb-dev)
//
// Per grid, in file order:
//   grid NAME TYPE CLASS VOXELS           type as NanoVDB names it (float, Vec3f), active voxels
//   world000 X Y Z                        the map (f64) applied to index point (0, 0, 0)
//   voxel_size X Y Z
//   index_bbox I0 J0 K0 I1 J1 K1          inclusive box of the active voxels
//   world_bbox X0 Y0 Z0 X1 Y1 Z1
//   restats identical | restats differ at byte N
//   v I J K VALUE [VALUE VALUE]           every active voxel, leaf by leaf (%.9g: f32 exactly)
//   end NAME
//
// "restats" copies the grid, recomputes its statistics, bounding boxes and checksum with
// NanoVDB's own gridStats and updateChecksum (full) and compares every byte with the file's.
// The voxels are found by walking the tree from the root through the child offsets, and each
// is read back through a ReadAccessor too. Exits 1 if a grid cannot be read, has a type other
// than float and Vec3f, or disagrees with itself (accessor, voxel count, file metadata).

#include <nanovdb/NanoVDB.h>
#include <nanovdb/util/GridChecksum.h>
#include <nanovdb/util/GridStats.h>
#include <nanovdb/util/HostBuffer.h>
#include <nanovdb/util/IO.h>

#include <cstdio>
#include <cstring>
#include <exception>
#include <string>
#include <vector>

namespace {

int failures = 0;

void fail(const std::string& what)
{
    std::fprintf(stderr, "nvdb_dump: %s\n", what.c_str());
    ++failures;
}

void printValue(float v) { std::printf(" %.9g", v); }
void printValue(const nanovdb::Vec3f& v) { std::printf(" %.9g %.9g %.9g", v[0], v[1], v[2]); }

bool same(float a, float b) { return std::memcmp(&a, &b, sizeof a) == 0; }
bool same(const nanovdb::Vec3f& a, const nanovdb::Vec3f& b)
{
    return same(a[0], b[0]) && same(a[1], b[1]) && same(a[2], b[2]);
}

template<typename T>
void dump(const nanovdb::GridHandle<nanovdb::HostBuffer>& handle, const nanovdb::io::GridMetaData& meta)
{
    const nanovdb::NanoGrid<T>* grid = handle.template grid<T>();
    const std::string name = grid->gridName();
    std::printf("grid %s %s %s %llu\n", name.c_str(), nanovdb::toStr(grid->gridType()),
                nanovdb::toStr(grid->gridClass()), (unsigned long long)grid->activeVoxelCount());
    if (meta.gridName != name || meta.voxelCount != grid->activeVoxelCount() ||
        meta.gridSize != grid->gridSize() || meta.gridType != grid->gridType()) {
        fail("grid " + name + ": the file's metadata does not describe the grid that follows it");
    }
    const nanovdb::Vec3d origin = grid->indexToWorld(nanovdb::Vec3d(0.0, 0.0, 0.0));
    std::printf("world000 %.17g %.17g %.17g\n", origin[0], origin[1], origin[2]);
    const nanovdb::Vec3d h = grid->voxelSize();
    std::printf("voxel_size %.17g %.17g %.17g\n", h[0], h[1], h[2]);
    const auto& ib = grid->indexBBox();
    std::printf("index_bbox %d %d %d %d %d %d\n", ib[0][0], ib[0][1], ib[0][2], ib[1][0], ib[1][1], ib[1][2]);
    const auto& wb = grid->worldBBox();
    std::printf("world_bbox %.17g %.17g %.17g %.17g %.17g %.17g\n", wb[0][0], wb[0][1], wb[0][2], wb[1][0],
                wb[1][1], wb[1][2]);

    nanovdb::HostBuffer copy = nanovdb::HostBuffer::create(handle.size());
    std::memcpy(copy.data(), handle.data(), handle.size());
    auto* recomputed = reinterpret_cast<nanovdb::NanoGrid<T>*>(copy.data());
    nanovdb::gridStats(*recomputed, nanovdb::StatsMode::All);
    nanovdb::updateChecksum(*recomputed, nanovdb::ChecksumMode::Full);
    const auto* a = static_cast<const unsigned char*>(handle.data());
    const auto* b = static_cast<const unsigned char*>(copy.data());
    // The first difference past the checksum (bytes 8..16), which any other one changes too.
    uint64_t differ = 16;
    while (differ < handle.size() && a[differ] == b[differ]) ++differ;
    if (differ == handle.size() && std::memcmp(a, b, 16) != 0) differ = 8;
    if (differ == handle.size()) {
        std::printf("restats identical\n");
    } else {
        std::printf("restats differ at byte %llu\n", (unsigned long long)differ);
    }

    auto acc = grid->getAccessor();
    uint64_t count = 0;
    for (auto upper = grid->tree().root().beginChild(); upper; ++upper) {
        for (auto lower = upper->beginChild(); lower; ++lower) {
            for (auto leaf = lower->beginChild(); leaf; ++leaf) {
                for (auto it = leaf->valueMask().beginOn(); it; ++it) {
                    const nanovdb::Coord ijk = leaf->offsetToGlobalCoord(*it);
                    const T value = leaf->getValue(*it);
                    std::printf("v %d %d %d", ijk[0], ijk[1], ijk[2]);
                    printValue(value);
                    std::printf("\n");
                    if (!acc.isActive(ijk) || !same(acc.getValue(ijk), value)) {
                        fail("grid " + name + ": the accessor disagrees with a leaf");
                    }
                    ++count;
                }
            }
        }
    }
    if (count != grid->activeVoxelCount()) {
        fail("grid " + name + ": the tree holds a different number of voxels than its count");
    }
    std::printf("end %s\n", name.c_str());
}

} // namespace

int main(int argc, char** argv)
{
    if (argc < 2) {
        std::fprintf(stderr, "usage: nvdb_dump FILE.nvdb...\n");
        return 2;
    }
    for (int i = 1; i < argc; ++i) {
        try {
            const auto handles = nanovdb::io::readGrids(argv[i]);
            const auto meta = nanovdb::io::readGridMetaData(argv[i]);
            std::printf("file %s grids %zu\n", argv[i], handles.size());
            if (meta.size() != handles.size()) fail("metadata and grids differ in number");
            for (size_t g = 0; g < handles.size() && g < meta.size(); ++g) {
                if (handles[g].template grid<float>()) {
                    dump<float>(handles[g], meta[g]);
                } else if (handles[g].template grid<nanovdb::Vec3f>()) {
                    dump<nanovdb::Vec3f>(handles[g], meta[g]);
                } else {
                    fail(std::string(argv[i]) + ": grid " + std::to_string(g) + " is neither float nor Vec3f");
                }
            }
        } catch (const std::exception& e) {
            fail(std::string(argv[i]) + ": " + e.what());
        }
    }
    return failures == 0 ? 0 : 1;
}
