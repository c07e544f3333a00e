#include "selftouch/sensor/recording.hpp"

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "selftouch/host/error.hpp"

namespace selftouch::host {
namespace {

void put16(std::uint8_t* p, std::uint16_t v) {
  p[0] = static_cast<std::uint8_t>(v);
  p[1] = static_cast<std::uint8_t>(v >> 8);
}
void put32(std::uint8_t* p, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}
void put64(std::uint8_t* p, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}
std::uint16_t get16(const std::uint8_t* p) { return static_cast<std::uint16_t>(p[0] | (p[1] << 8)); }
std::uint32_t get32(const std::uint8_t* p) {
  std::uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}
std::uint64_t get64(const std::uint8_t* p) {
  std::uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}

}  // namespace

RecordingWriter::RecordingWriter(const std::string& path, std::int64_t start_ns, std::uint8_t link)
    : file_(path) {
  std::uint8_t header[kRecordingHeaderBytes] = {};
  std::memcpy(header, kRecordingMagic, sizeof(kRecordingMagic));
  put16(header + 8, kRecordingVersion);
  put16(header + 10, static_cast<std::uint16_t>(kRecordingHeaderBytes));
  header[12] = link;
  put64(header + 16, static_cast<std::uint64_t>(start_ns));
  file_.write(header, sizeof(header));
}

void RecordingWriter::append(std::span<const std::uint8_t> bytes, std::int64_t host_ns) {
  std::size_t offset = 0;
  while (offset < bytes.size()) {
    const std::size_t n = std::min<std::size_t>(bytes.size() - offset, kMaxChunkBytes);
    std::uint8_t head[kRecordingChunkHeaderBytes];
    put32(head, static_cast<std::uint32_t>(n));
    put64(head + 4, static_cast<std::uint64_t>(host_ns));
    file_.write(head, sizeof(head));
    file_.write(bytes.data() + offset, n);
    ++chunks_;
    bytes_ += n;
    offset += n;
  }
}

void RecordingWriter::commit() {
  std::uint8_t footer[kRecordingFooterBytes] = {};
  put32(footer, kRecordingFooterMarker);
  put64(footer + 8, chunks_);
  put64(footer + 16, bytes_);
  file_.write(footer, sizeof(footer));
  file_.commit();
}

Recording readRecording(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (f == nullptr) throw SystemError("cannot open recording '" + path + "'", errno);
  std::vector<std::uint8_t> data;
  std::uint8_t buf[65536];
  std::size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof(buf), f)) > 0) data.insert(data.end(), buf, buf + n);
  const bool failed = std::ferror(f) != 0;
  std::fclose(f);
  if (failed) throw SystemError("cannot read recording '" + path + "'", EIO);

  auto bad = [&](std::size_t offset, const std::string& what) {
    return ConfigError(path, 0, "",
                       "not a valid selftouch recording at byte " + std::to_string(offset) + ": " + what);
  };
  if (data.size() < kRecordingHeaderBytes + kRecordingFooterBytes) throw bad(0, "file too short");
  if (std::memcmp(data.data(), kRecordingMagic, sizeof(kRecordingMagic)) != 0) throw bad(0, "bad magic");
  const std::uint16_t version = get16(data.data() + 8);
  if (version != kRecordingVersion) {
    throw bad(8, "format version " + std::to_string(version) + " (this build reads version " +
                     std::to_string(kRecordingVersion) + ")");
  }
  const std::size_t header_size = get16(data.data() + 10);
  if (header_size < kRecordingHeaderBytes || header_size > data.size()) throw bad(10, "bad header size");
  Recording rec;
  rec.link = data[12];
  if (rec.link != kRecordingLinkUsbStream) throw bad(12, "unknown link kind " + std::to_string(rec.link));
  rec.start_ns = static_cast<std::int64_t>(get64(data.data() + 16));
  std::size_t pos = header_size;
  for (;;) {
    if (pos + 4 > data.size()) throw bad(pos, "truncated (no footer: the recording was not finished)");
    const std::uint32_t size = get32(data.data() + pos);
    if (size == kRecordingFooterMarker) {
      if (pos + kRecordingFooterBytes != data.size()) throw bad(pos, "footer not at the end of the file");
      const std::uint64_t chunks = get64(data.data() + pos + 8);
      const std::uint64_t bytes = get64(data.data() + pos + 16);
      if (chunks != rec.chunks.size() || bytes != rec.bytes)
        throw bad(pos, "footer does not match the chunks");
      return rec;
    }
    if (size == 0 || size > kMaxChunkBytes) throw bad(pos, "bad chunk size " + std::to_string(size));
    if (pos + kRecordingChunkHeaderBytes + size > data.size()) throw bad(pos, "truncated chunk");
    RecordedChunk chunk;
    chunk.host_ns = static_cast<std::int64_t>(get64(data.data() + pos + 4));
    const auto* begin = data.data() + pos + kRecordingChunkHeaderBytes;
    chunk.bytes.assign(begin, begin + size);
    rec.bytes += size;
    rec.chunks.push_back(std::move(chunk));
    pos += kRecordingChunkHeaderBytes + size;
  }
}

}  // namespace selftouch::host
