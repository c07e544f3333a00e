#include "selftouch/sensor/recording.hpp"

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "selftouch/host/error.hpp"
#include "selftouch/wire/byte_order.hpp"

namespace selftouch::host {

RecordingWriter::RecordingWriter(const std::string& path, std::int64_t start_ns, std::uint8_t link)
    : file_(path) {
  std::uint8_t header[kRecordingHeaderBytes] = {};
  std::memcpy(header, kRecordingMagic, sizeof(kRecordingMagic));
  wire::putU16(header + 8, kRecordingVersion);
  wire::putU16(header + 10, static_cast<std::uint16_t>(kRecordingHeaderBytes));
  header[12] = link;
  wire::putU64(header + 16, static_cast<std::uint64_t>(start_ns));
  file_.write(header, sizeof(header));
}

void RecordingWriter::append(std::span<const std::uint8_t> bytes, std::int64_t host_ns) {
  std::size_t offset = 0;
  while (offset < bytes.size()) {
    const std::size_t n = std::min<std::size_t>(bytes.size() - offset, kMaxChunkBytes);
    std::uint8_t head[kRecordingChunkHeaderBytes];
    wire::putU32(head, static_cast<std::uint32_t>(n));
    wire::putU64(head + 4, static_cast<std::uint64_t>(host_ns));
    file_.write(head, sizeof(head));
    file_.write(bytes.data() + offset, n);
    ++chunks_;
    bytes_ += n;
    offset += n;
  }
}

void RecordingWriter::commit() {
  std::uint8_t footer[kRecordingFooterBytes] = {};
  wire::putU32(footer, kRecordingFooterMarker);
  wire::putU64(footer + 8, chunks_);
  wire::putU64(footer + 16, bytes_);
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
  const std::uint16_t version = wire::getU16(data.data() + 8);
  if (version != kRecordingVersion) {
    throw bad(8, "format version " + std::to_string(version) + " (this build reads version " +
                     std::to_string(kRecordingVersion) + ")");
  }
  const std::size_t header_size = wire::getU16(data.data() + 10);
  if (header_size < kRecordingHeaderBytes || header_size > data.size()) throw bad(10, "bad header size");
  Recording rec;
  rec.link = data[12];
  if (rec.link != kRecordingLinkUsbStream) throw bad(12, "unknown link kind " + std::to_string(rec.link));
  rec.start_ns = static_cast<std::int64_t>(wire::getU64(data.data() + 16));
  std::size_t pos = header_size;
  for (;;) {
    if (pos + 4 > data.size()) throw bad(pos, "truncated (no footer: the recording was not finished)");
    const std::uint32_t size = wire::getU32(data.data() + pos);
    if (size == kRecordingFooterMarker) {
      if (pos + kRecordingFooterBytes != data.size()) throw bad(pos, "footer not at the end of the file");
      const std::uint64_t chunks = wire::getU64(data.data() + pos + 8);
      const std::uint64_t bytes = wire::getU64(data.data() + pos + 16);
      if (chunks != rec.chunks.size() || bytes != rec.bytes)
        throw bad(pos, "footer does not match the chunks");
      return rec;
    }
    if (size == 0 || size > kMaxChunkBytes) throw bad(pos, "bad chunk size " + std::to_string(size));
    if (pos + kRecordingChunkHeaderBytes + size > data.size()) throw bad(pos, "truncated chunk");
    RecordedChunk chunk;
    chunk.host_ns = static_cast<std::int64_t>(wire::getU64(data.data() + pos + 4));
    const auto* begin = data.data() + pos + kRecordingChunkHeaderBytes;
    chunk.bytes.assign(begin, begin + size);
    rec.bytes += size;
    rec.chunks.push_back(std::move(chunk));
    pos += kRecordingChunkHeaderBytes + size;
  }
}

}  // namespace selftouch::host
