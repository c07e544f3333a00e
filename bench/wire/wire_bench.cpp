// Wire codec throughput: decoding a USB feature stream as the host receives it (64-byte bulk
// packets) and encoding feature frames as the firmware does every scan frame.
#include <benchmark/benchmark.h>

#include <array>
#include <cstdint>
#include <vector>

#include "selftouch/wire/can_messages.hpp"
#include "selftouch/wire/stream_decoder.hpp"
#include "selftouch/wire/usb_messages.hpp"

namespace selftouch::wire {
namespace {

constexpr std::size_t kStreamFrames = 8192;

features::ContactFeatures sampleFeatures(std::uint32_t i) {
  features::ContactFeatures f;
  f.pressure = 5000 + (i % 1000);
  f.cop_x_um = static_cast<std::int32_t>(i % 20000) - 10000;
  f.cop_y_um = 2500 - static_cast<std::int32_t>(i % 5000);
  f.peak = 800;
  f.area = 9;
  f.region_count = 1;
  f.flags = features::kFlagContact;
  return f;
}

const std::vector<std::uint8_t>& featureStream() {
  static const std::vector<std::uint8_t> stream = [] {
    std::vector<std::uint8_t> s(kStreamFrames * kFeatureFrameSize);
    for (std::uint32_t i = 0; i < kStreamFrames; ++i) {
      std::span<std::uint8_t> out(s.data() + i * kFeatureFrameSize, kFeatureFrameSize);
      if (!encodeFeatureFrame(out, {i, i * 526u}, sampleFeatures(i)).isOk()) std::abort();
    }
    return s;
  }();
  return stream;
}

// Decode + payload decode of every frame, the stream cut into `chunk` byte pieces.
void decodeStream(benchmark::State& state, std::size_t chunk) {
  const std::vector<std::uint8_t>& stream = featureStream();
  StreamDecoder decoder;
  std::uint64_t frames = 0;
  std::int64_t checksum = 0;
  for (auto _ : state) {
    for (std::size_t pos = 0; pos < stream.size(); pos += chunk) {
      const std::size_t n = std::min(chunk, stream.size() - pos);
      decoder.decode(std::span<const std::uint8_t>(stream.data() + pos, n), [&](const FrameView& frame) {
        Result<features::ContactFeatures> f = decodeFeatureFrame(frame);
        checksum += f->cop_x_um;
        ++frames;
      });
    }
    benchmark::DoNotOptimize(checksum);
  }
  if (frames != kStreamFrames * static_cast<std::uint64_t>(state.iterations()) ||
      decoder.stats().crc_errors != 0) {
    state.SkipWithError("decoder lost frames");
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(frames));
  state.SetBytesProcessed(static_cast<std::int64_t>(stream.size()) * state.iterations());
}

void BM_UsbFeatureDecode(benchmark::State& state) { decodeStream(state, 64); }
BENCHMARK(BM_UsbFeatureDecode);

void BM_UsbFeatureDecodeChunk(benchmark::State& state) {
  decodeStream(state, static_cast<std::size_t>(state.range(0)));
}
BENCHMARK(BM_UsbFeatureDecodeChunk)->Arg(1)->Arg(512)->Arg(16384);

void BM_UsbFeatureEncode(benchmark::State& state) {
  std::array<std::uint8_t, kFeatureFrameSize> out{};
  std::uint32_t seq = 0;
  for (auto _ : state) {
    const features::ContactFeatures f = sampleFeatures(seq);
    Result<std::size_t> n = encodeFeatureFrame(out, {seq, seq * 526u}, f);
    benchmark::DoNotOptimize(n);
    benchmark::DoNotOptimize(out.data());
    ++seq;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_UsbFeatureEncode);

void BM_CanFeatureEncodeDecode(benchmark::State& state) {
  std::uint32_t seq = 0;
  std::int64_t checksum = 0;
  for (auto _ : state) {
    Result<CanFrame> frame = encodeCanFeatures(3, seq, sampleFeatures(seq));
    Result<CanFeatures> back = decodeCanFeatures(*frame);
    checksum += back->cop_x_um;
    ++seq;
  }
  benchmark::DoNotOptimize(checksum);
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_CanFeatureEncodeDecode);

}  // namespace
}  // namespace selftouch::wire
