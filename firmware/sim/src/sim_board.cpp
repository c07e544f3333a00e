#include "selftouch/fwsim/sim_board.hpp"

#include <algorithm>
#include <cstring>

namespace selftouch::fwsim {

// ---- scan -------------------------------------------------------------------------------------------

Status SimScanDriver::start(const hal::ScanTiming& timing, hal::ScanSink& sink) {
  timing_ = timing;
  sink_ = &sink;
  ++starts_;
  return Status::ok();
}

bool SimScanDriver::deliverRow(int row, const geometry::TaxelFrame& frame, std::uint64_t t_us) {
  if (sink_ == nullptr) return false;
  std::uint16_t columns[geometry::kCols];
  for (int k = 0; k < geometry::kCols; ++k) {
    columns[k] = frame[static_cast<std::size_t>(geometry::taxelIndex(row, timing_.column_order[k]))];
  }
  sink_->onRowCaptured(row, columns, t_us);
  return true;
}

bool SimScanDriver::deliver(const geometry::TaxelFrame& frame, std::uint64_t t_us) {
  if (sink_ == nullptr) return false;
  const std::uint64_t row_us = timing_.frame_period_us / geometry::kRows;
  for (int k = 0; k < geometry::kRows; ++k) {
    if (!deliverRow(timing_.row_order[k], frame, t_us + static_cast<std::uint64_t>(k) * row_us)) return false;
  }
  return true;
}

// ---- USB --------------------------------------------------------------------------------------------

SimUsbLink::SimUsbLink(std::size_t tx_capacity, std::size_t rx_capacity)
    : tx_(tx_capacity), rx_(rx_capacity) {}

Status SimUsbLink::write(const std::uint8_t* data, std::size_t size) {
  if (!connected_) return StatusCode::kUnavailable;
  if (size > tx_.size()) return StatusCode::kInvalidArgument;
  if (size > tx_.size() - tx_len_) return StatusCode::kResourceExhausted;
  std::memcpy(tx_.data() + tx_len_, data, size);
  tx_len_ += size;
  return Status::ok();
}

std::size_t SimUsbLink::read(std::uint8_t* out, std::size_t capacity) {
  const std::size_t n = std::min(capacity, rx_len_);
  for (std::size_t i = 0; i < n; ++i) out[i] = rx_[(rx_head_ + i) % rx_.size()];
  rx_head_ = (rx_head_ + n) % rx_.size();
  rx_len_ -= n;
  return n;
}

std::size_t SimUsbLink::takeTx(std::vector<std::uint8_t>& out) {
  const std::size_t n = tx_len_;
  out.insert(out.end(), tx_.begin(), tx_.begin() + static_cast<std::ptrdiff_t>(n));
  tx_len_ = 0;
  return n;
}

bool SimUsbLink::hostWrite(std::span<const std::uint8_t> bytes) {
  if (bytes.size() > rx_.size() - rx_len_) return false;
  for (const std::uint8_t b : bytes) {
    rx_[(rx_head_ + rx_len_) % rx_.size()] = b;
    ++rx_len_;
  }
  return true;
}

// ---- CAN --------------------------------------------------------------------------------------------

namespace {
// Worst-case length of a classic standard-id data frame with n data bytes, stuff bits included,
// plus the 3-bit interframe space: 8n + 44 bits before stuffing, up to (34 + 8n − 1)/4 stuff bits.
std::uint32_t frameBits(std::uint8_t dlc) {
  const std::uint32_t n = dlc > 8 ? 8 : dlc;
  return 8 * n + 44 + (34 + 8 * n - 1) / 4 + 3;
}
}  // namespace

SimCanLink::SimCanLink(const hal::Clock& clock, std::uint32_t bitrate, int mailboxes,
                       std::size_t log_capacity)
    : clock_(clock), bitrate_(bitrate), mailboxes_(mailboxes), log_(log_capacity), rx_(256) {
  pending_.reserve(static_cast<std::size_t>(mailboxes));
  pending_done_us_.reserve(static_cast<std::size_t>(mailboxes));
}

void SimCanLink::settle() {
  const std::uint64_t now = clock_.nowUs();
  std::size_t done = 0;
  while (done < pending_.size() && pending_done_us_[done] <= now) ++done;
  for (std::size_t i = 0; i < done; ++i) {
    if (log_len_ == log_.size()) {  // host not reading: overwrite the oldest
      log_head_ = (log_head_ + 1) % log_.size();
      --log_len_;
      ++lost_;
    }
    log_[(log_head_ + log_len_) % log_.size()] = pending_[i];
    ++log_len_;
  }
  pending_.erase(pending_.begin(), pending_.begin() + static_cast<std::ptrdiff_t>(done));
  pending_done_us_.erase(pending_done_us_.begin(),
                         pending_done_us_.begin() + static_cast<std::ptrdiff_t>(done));
}

Status SimCanLink::send(const hal::CanFrame& frame) {
  if (bus_off_) return StatusCode::kUnavailable;
  settle();
  if (static_cast<int>(pending_.size()) >= mailboxes_) return StatusCode::kResourceExhausted;
  const std::uint64_t now = clock_.nowUs();
  const std::uint32_t bits = frameBits(frame.dlc);
  const std::uint64_t start = std::max(now, bus_free_us_);
  // Bus time in µs, rounded up, at the configured bit rate.
  const std::uint64_t duration = (static_cast<std::uint64_t>(bits) * 1000000u + bitrate_ - 1) / bitrate_;
  bus_free_us_ = start + duration;
  bus_bits_ += bits;
  pending_.push_back(frame);
  pending_done_us_.push_back(bus_free_us_);
  return Status::ok();
}

bool SimCanLink::receive(hal::CanFrame& out) {
  if (rx_len_ == 0) return false;
  out = rx_[rx_head_];
  rx_head_ = (rx_head_ + 1) % rx_.size();
  --rx_len_;
  return true;
}

std::size_t SimCanLink::takeSent(std::vector<hal::CanFrame>& out) {
  settle();
  const std::size_t n = log_len_;
  for (std::size_t i = 0; i < n; ++i) out.push_back(log_[(log_head_ + i) % log_.size()]);
  log_head_ = 0;
  log_len_ = 0;
  return n;
}

bool SimCanLink::inject(const hal::CanFrame& frame) {
  if (rx_len_ == rx_.size()) return false;
  rx_[(rx_head_ + rx_len_) % rx_.size()] = frame;
  ++rx_len_;
  return true;
}

// ---- settings -----------------------------------------------------------------------------------------

Status SimSettingsStore::load(std::uint8_t* out, std::size_t out_capacity, std::size_t& size) {
  if (!has_blob_) return StatusCode::kUnavailable;
  if (blob_.size() > out_capacity) return StatusCode::kOutOfRange;
  std::copy(blob_.begin(), blob_.end(), out);
  size = blob_.size();
  return Status::ok();
}

Status SimSettingsStore::store(const std::uint8_t* data, std::size_t size) {
  if (size > capacity_) return StatusCode::kOutOfRange;
  if (fail_next_) {
    fail_next_ = false;
    return StatusCode::kInternal;
  }
  blob_.assign(data, data + size);
  has_blob_ = true;
  ++stores_;
  return Status::ok();
}

void SimSettingsStore::setBlob(std::span<const std::uint8_t> bytes) {
  blob_.assign(bytes.begin(), bytes.end());
  has_blob_ = true;
}

}  // namespace selftouch::fwsim
