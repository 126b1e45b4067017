// openvdb_read_time: how long OpenVDB itself takes to read one grid of a .vdb file, and its
// memory. Times openvdb::io::File(FILE) + open(false) (delayed loading OFF, so every leaf
// buffer is read and decompressed) + readGrid(NAME) + close(), with a steady clock, after
// openvdb::initialize() (untimed). Prints one line of key=value:
//   read_ms=...   the timed read (first repeat; the median and all repeats follow if R > 1)
//   rss_before_kb / peak_rss_kb   getrusage(RUSAGE_SELF).ru_maxrss before the read and at exit
//                 (peak of the whole process: library, file buffers and the grid)
//   active_voxels, leaves, mem_bytes (tree memUsage), file_bytes
//
//   openvdb_read_time FILE GRID [REPEATS]
// REPEATS > 1 re-reads in the same process (the peak RSS is then that of the largest read,
// which is the same grid each time). tools/openvdb_read_time.sh runs one fresh process per
// repeat instead and takes the medians. Build: see openvdb_read_time.sh (g++ -O2 ... -lopenvdb).

#include <openvdb/openvdb.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <sys/resource.h>
#include <sys/stat.h>
#include <vector>

static long maxRssKb() {
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    return ru.ru_maxrss;  // KiB on Linux
}

int main(int argc, char** argv) {
    if (argc < 3 || argc > 4) {
        std::fprintf(stderr, "usage: openvdb_read_time FILE GRID [REPEATS]\n");
        return 2;
    }
    const std::string path = argv[1], name = argv[2];
    const int repeats = argc > 3 ? std::max(1, std::atoi(argv[3])) : 1;
    openvdb::initialize();
    const long before = maxRssKb();
    std::vector<double> ms;
    unsigned long long active = 0, leaves = 0, mem = 0;
    for (int r = 0; r < repeats; ++r) {
        openvdb::GridBase::Ptr grid;
        const auto t0 = std::chrono::steady_clock::now();
        try {
            openvdb::io::File file(path);
            file.open(/*delayLoad=*/false);
            grid = file.readGrid(name);
            file.close();
        } catch (const openvdb::Exception& e) {
            std::fprintf(stderr, "openvdb_read_time: %s: %s\n", path.c_str(), e.what());
            return 1;
        }
        const auto t1 = std::chrono::steady_clock::now();
        ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
        active = grid->activeVoxelCount();
        mem = grid->memUsage();
        if (auto fg = openvdb::gridPtrCast<openvdb::FloatGrid>(grid)) leaves = fg->tree().leafCount();
    }
    struct stat st;
    stat(path.c_str(), &st);
    std::vector<double> sorted = ms;
    std::sort(sorted.begin(), sorted.end());
    std::printf("read_ms=%.3f median_ms=%.3f min_ms=%.3f repeats=%d rss_before_kb=%ld peak_rss_kb=%ld "
                "active_voxels=%llu leaves=%llu mem_bytes=%llu file_bytes=%lld openvdb=%s",
                ms[0], sorted[sorted.size() / 2], sorted[0], repeats, before, maxRssKb(), active, leaves, mem,
                (long long)st.st_size, OPENVDB_LIBRARY_VERSION_STRING);
    if (repeats > 1) {
        std::printf(" all_ms=");
        for (size_t i = 0; i < ms.size(); ++i) std::printf("%s%.3f", i ? "," : "", ms[i]);
    }
    std::printf("\n");
    return 0;
}
