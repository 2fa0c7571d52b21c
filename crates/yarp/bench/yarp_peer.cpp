// C++ YARP 3.5 peer for the side-by-side benchmark (crates/yarp/examples/yarp_bench.rs):
// the same two streams as the Rust peer, 640x480 RGB + float depth, through BufferedPorts.
//   yarp_peer write PREFIX SECONDS HZ   (HZ 0 = as fast as possible)
//   yarp_peer read  PREFIX SECONDS
// Prints one JSON line. Times are wall-clock seconds (the Stamp carries the send time).
#include <yarp/os/BufferedPort.h>
#include <yarp/os/Network.h>
#include <yarp/os/Stamp.h>
#include <yarp/os/SystemClock.h>
#include <yarp/sig/Image.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

using namespace yarp::os;
using namespace yarp::sig;

static double now() { return SystemClock::nowSystem(); }

int main(int argc, char** argv) {
    if (argc < 4) {
        std::fprintf(stderr, "usage: yarp_peer write|read PREFIX SECONDS [HZ]\n");
        return 2;
    }
    Network yarp;
    const std::string mode = argv[1], prefix = argv[2];
    const double secs = std::atof(argv[3]);
    const double hz = argc > 4 ? std::atof(argv[4]) : 0.0;
    const int w = 640, h = 480;
    if (mode == "write") {
        BufferedPort<ImageOf<PixelRgb>> rgb;
        BufferedPort<ImageOf<PixelFloat>> depth;
        if (!rgb.open(prefix + "/rgb:o") || !depth.open(prefix + "/depth:o")) return 3;
        const double t0 = now();
        while (rgb.getOutputCount() == 0 || depth.getOutputCount() == 0) {
            if (now() - t0 > 30) return 4;
            SystemClock::delaySystem(0.005);
        }
        int seq = 0;
        const double start = now();
        while (now() - start < secs) {
            Stamp st(seq, now());
            ImageOf<PixelFloat>& d = depth.prepare();
            d.resize(w, h);
            float* dp = reinterpret_cast<float*>(d.getRawImage());
            for (int i = 0; i < w * h; i++) dp[i] = 0.5f + 0.001f * ((i + seq) % 1000);
            depth.setEnvelope(st);
            depth.write();
            ImageOf<PixelRgb>& r = rgb.prepare();
            r.resize(w, h);
            std::fill(r.getRawImage(), r.getRawImage() + r.getRawImageSize(), (unsigned char)(seq & 0xff));
            rgb.setEnvelope(st);
            rgb.write();
            seq++;
            if (hz > 0) {
                const double next = start + seq / hz;
                const double wait = next - now();
                if (wait > 0) SystemClock::delaySystem(wait);
            }
        }
        rgb.waitForWrite();
        depth.waitForWrite();
        SystemClock::delaySystem(0.5);
        std::printf("{\"written\": %d, \"seconds\": %.3f}\n", seq, now() - start);
        return 0;
    }
    BufferedPort<ImageOf<PixelRgb>> rgb;
    BufferedPort<ImageOf<PixelFloat>> depth;
    if (!rgb.open(prefix + "/rgb:i") || !depth.open(prefix + "/depth:i")) return 3;
    std::atomic<bool> done{false};
    std::thread watchdog([&] {
        const double t0 = now();
        while (now() - t0 < secs) SystemClock::delaySystem(0.05);
        done = true;
        rgb.interrupt();
        depth.interrupt();
    });
    std::vector<double> lat;
    int pairs = 0, bad = 0, last_depth_seq = -1;
    double first = 0, last = 0;
    while (!done) {
        ImageOf<PixelRgb>* r = rgb.read(true);
        if (r == nullptr) break;
        Stamp rs;
        rgb.getEnvelope(rs);
        // The depth of this frame was sent before its rgb.
        while (last_depth_seq < rs.getCount()) {
            ImageOf<PixelFloat>* d = depth.read(true);
            if (d == nullptr) break;
            Stamp ds;
            depth.getEnvelope(ds);
            last_depth_seq = ds.getCount();
            if (d->width() != w || d->height() != h) bad++;
        }
        if (r->width() != w || r->height() != h) bad++;
        if (last_depth_seq == rs.getCount()) {
            const double t = now();
            if (pairs == 0) first = t;
            last = t;
            pairs++;
            lat.push_back((t - rs.getTime()) * 1000.0);
        }
    }
    watchdog.join();
    std::sort(lat.begin(), lat.end());
    auto q = [&](double p) { return lat.empty() ? 0.0 : lat[std::min(lat.size() - 1, (size_t)(p * lat.size()))]; };
    double mean = 0;
    for (double v : lat) mean += v;
    if (!lat.empty()) mean /= lat.size();
    std::printf("{\"pairs\": %d, \"bad\": %d, \"span_s\": %.4f, \"latency_ms\": {\"mean\": %.3f, \"p50\": %.3f, \"p95\": %.3f, \"max\": %.3f}}\n",
                pairs, bad, last - first, mean, q(0.5), q(0.95), lat.empty() ? 0.0 : lat.back());
    return 0;
}
