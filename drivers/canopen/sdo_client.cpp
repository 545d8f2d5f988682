#include "tau/canopen/sdo_client.hpp"

#include <cstdio>

#include "tau/canopen/config.hpp"

#include "hex.hpp"

namespace tau::canopen {
namespace {

using detail::hex;

}  // namespace

std::string node_name(std::uint8_t node_id) { return "drive node " + std::to_string(node_id); }

void SdoClient::begin(bool read, std::uint16_t index, std::uint8_t subindex, std::uint32_t value,
                      std::uint8_t size) noexcept {
  transfer_ = SdoTransfer{};
  transfer_.result = SdoResult::kPending;
  transfer_.read = read;
  transfer_.index = index;
  transfer_.subindex = subindex;
  transfer_.value = value;
  transfer_.size = size;
  transfer_.retries_left = retries_;
}

bool SdoClient::begin_bytes(std::uint16_t index, std::uint8_t subindex, std::string_view bytes) noexcept {
  if (bytes.empty() || bytes.size() > transfer_.data.size()) return false;
  if (bytes.size() <= 4) {
    std::uint32_t value = 0;
    for (std::size_t i = 0; i < bytes.size(); ++i) {
      value |= static_cast<std::uint32_t>(static_cast<std::uint8_t>(bytes[i])) << (8 * i);
    }
    begin(false, index, subindex, value, static_cast<std::uint8_t>(bytes.size()));
    return true;
  }
  begin(false, index, subindex, 0, 0);
  transfer_.bytes = true;
  transfer_.length = static_cast<std::uint16_t>(bytes.size());
  for (std::size_t i = 0; i < bytes.size(); ++i) transfer_.data[i] = bytes[i];
  return true;
}

namespace {
/// The next download segment of `t` (at most 7 bytes from offset); advances the offset.
SdoSegment next_download_segment(std::uint8_t node, SdoTransfer& t) noexcept {
  SdoSegment seg{node, t.toggle};
  const int left = t.length - t.offset;
  seg.length = static_cast<std::uint8_t>(left > 7 ? 7 : left);
  for (std::uint8_t i = 0; i < seg.length; ++i) seg.data[i] = static_cast<std::uint8_t>(t.data[t.offset + i]);
  t.offset = static_cast<std::uint16_t>(t.offset + seg.length);
  seg.last = t.offset >= t.length;
  return seg;
}
}  // namespace

bool SdoClient::pump(std::int64_t now_ns, can_frame& out) noexcept {
  SdoTransfer& t = transfer_;
  if (t.result != SdoResult::kPending) return false;
  if (t.sent && now_ns < t.deadline_ns) return false;
  if (t.sent) {  // timed out: abort this request first, the retry goes out with the next pump
    encode(Sdo{node_id_, SdoKind::kAbortByClient, t.index, t.subindex, 0, kSdoAbortTimeout}, out);
    if (t.retries_left == 0) {
      t.result = SdoResult::kTimedOut;
      t.abort_code = kSdoAbortTimeout;
    } else {
      --t.retries_left;
      t.sent = false;
    }
    return true;
  }
  if (t.read) {
    t.segmented = false;  // a retry starts the upload from the top
    t.length = 0;
    encode(Sdo{node_id_, SdoKind::kUploadRequest, t.index, t.subindex, 0, 0}, out);
  } else if (t.bytes) {
    t.segmented = false;  // a retry starts the download from the top
    t.offset = 0;
    encode(Sdo{node_id_, SdoKind::kDownloadSegmented, t.index, t.subindex, 0, t.length}, out);
  } else {
    encode(Sdo{node_id_, SdoKind::kDownloadRequest, t.index, t.subindex, t.size, t.value}, out);
  }
  t.sent = true;
  t.deadline_ns = now_ns + static_cast<std::int64_t>(timeout_ms_) * kNsPerMs;
  return true;
}

bool SdoClient::on_response(const Sdo& sdo, can_frame& out) noexcept {
  SdoTransfer& t = transfer_;
  if (t.result != SdoResult::kPending || !t.sent) return false;  // stale or unsolicited
  if (sdo.index != t.index || sdo.subindex != t.subindex) return false;
  if (t.segmented && sdo.kind != SdoKind::kAbortByServer) return false;  // segments come apart
  switch (sdo.kind) {
    case SdoKind::kAbortByServer:
      t.result = SdoResult::kAborted;
      t.abort_code = sdo.value;
      return false;
    case SdoKind::kDownloadResponse:
      if (t.read) return false;
      if (!t.bytes) {
        t.result = SdoResult::kDone;
        return false;
      }
      t.segmented = true;  // the server takes the segmented download: the first segment
      t.toggle = false;
      t.offset = 0;
      encode_download_segment(next_download_segment(node_id_, t), out);
      return true;
    case SdoKind::kUploadResponse:
      if (t.read) {
        t.value = sdo.value;
        t.length = sdo.size;
        for (std::uint8_t i = 0; i < sdo.size; ++i) {
          t.data[i] = static_cast<char>((sdo.value >> (8 * i)) & 0xFF);
        }
        t.result = SdoResult::kDone;
      }
      return false;
    case SdoKind::kUploadSegmented: {
      if (!t.read) return false;
      t.segmented = true;
      t.toggle = false;
      t.announced = sdo.value;
      t.length = 0;
      // The first segment has what is left of the request's time; each next one its own.
      encode_segment_request(SdoSegment{node_id_, t.toggle}, out);
      return true;
    }
    default: return false;
  }
}

bool SdoClient::on_segment(const SdoSegment& seg, std::int64_t now_ns, can_frame& out) noexcept {
  SdoTransfer& t = transfer_;
  if (t.result != SdoResult::kPending || !t.segmented) return false;  // stale or unsolicited
  const auto abort = [&](std::uint32_t code) {
    t.result = SdoResult::kAborted;
    t.abort_code = code;
    t.client_abort = true;
    encode(Sdo{node_id_, SdoKind::kAbortByClient, t.index, t.subindex, 0, code}, out);
    return true;
  };
  if (seg.toggle != t.toggle) return abort(kSdoAbortToggle);
  if (t.length + seg.length > t.data.size() ||
      (t.announced != 0 && t.length + seg.length > t.announced)) {
    return abort(kSdoAbortOutOfMemory);
  }
  for (std::uint8_t i = 0; i < seg.length; ++i) t.data[t.length++] = static_cast<char>(seg.data[i]);
  if (seg.last) {
    if (t.announced != 0 && t.length != t.announced) return abort(kSdoAbortTypeMismatch);
    t.value = t.length;
    t.result = SdoResult::kDone;
    return false;
  }
  t.toggle = !t.toggle;
  encode_segment_request(SdoSegment{node_id_, t.toggle}, out);
  t.deadline_ns = now_ns + static_cast<std::int64_t>(timeout_ms_) * kNsPerMs;
  return true;
}

bool SdoClient::on_download_segment_response(const SdoSegment& seg, std::int64_t now_ns,
                                             can_frame& out) noexcept {
  SdoTransfer& t = transfer_;
  if (t.result != SdoResult::kPending || !t.segmented || t.read) return false;  // stale
  if (seg.toggle != t.toggle) {
    t.result = SdoResult::kAborted;
    t.abort_code = kSdoAbortToggle;
    t.client_abort = true;
    encode(Sdo{node_id_, SdoKind::kAbortByClient, t.index, t.subindex, 0, kSdoAbortToggle}, out);
    return true;
  }
  if (t.offset >= t.length) {
    t.result = SdoResult::kDone;
    return false;
  }
  t.toggle = !t.toggle;
  encode_download_segment(next_download_segment(node_id_, t), out);
  t.deadline_ns = now_ns + static_cast<std::int64_t>(timeout_ms_) * kNsPerMs;
  return true;
}

SdoError SdoClient::error() const noexcept {
  const SdoTransfer& t = transfer_;
  SdoError e;
  e.node = node_id_;
  e.index = t.index;
  e.subindex = t.subindex;
  e.read = t.read;
  switch (t.result) {
    case SdoResult::kAborted:
      e.kind = t.client_abort ? SdoError::Kind::kProtocol : SdoError::Kind::kAbort;
      e.abort_code = t.abort_code;
      break;
    case SdoResult::kTimedOut:
      e.kind = SdoError::Kind::kTimeout;
      e.abort_code = t.abort_code;
      break;
    case SdoResult::kMismatch:
      e.kind = SdoError::Kind::kReadBack;
      e.value = t.value;
      e.expected = t.expected;
      e.mask = t.mask;
      break;
    default: break;  // not failed: nothing to tell
  }
  return e;
}

std::string SdoClient::error_text(const char* what) const {
  const SdoTransfer& t = transfer_;
  std::string s = node_name(node_id_) + ": SDO " + (t.read ? "read " : "write ") + hex(t.index, 4) + ":" +
                  hex(t.subindex, 2).substr(2);
  if (!t.read && t.bytes) s += " of " + std::to_string(t.length) + " bytes (segmented)";
  if (!t.read && !t.bytes) s += " = " + std::to_string(t.value);
  switch (t.result) {
    case SdoResult::kAborted:
      s += " aborted with " + hex(t.abort_code, 8) + " (" + std::string(sdo_abort_text(t.abort_code)) + ")";
      break;
    case SdoResult::kTimedOut:
      s += ": no response within " + std::to_string(timeout_ms_) + " ms (" + std::to_string(retries_ + 1) +
           " tries)";
      break;
    case SdoResult::kMismatch:
      s += ": read back " + hex(t.value, 8) + ", expected " + hex(t.expected, 8) +
           (t.mask != 0xFFFFFFFFU ? " in the bits " + hex(t.mask, 8) : std::string()) +
           (t.what[0] != '\0' ? " (" + std::string(t.what) + ")" : std::string());
      break;
    default: s += ": failed"; break;
  }
  return s + (what != nullptr ? std::string(" ") + what : std::string());
}

}  // namespace tau::canopen
