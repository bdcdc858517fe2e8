#include "cell/services/durable_queue.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstring>
#include <stdexcept>

#include <fmt/format.h>

#include "plc_io/log.hpp"

namespace cell::services {
namespace {

// Record: u32 body length | body | u32 FNV-1a of the body. Body: u64 seq | u8 retain | u16 topic
// length | topic | payload. Integers little-endian (the host's: the file stays on its machine).
constexpr std::size_t kHeader = 4, kTrailer = 4, kBodyFixed = 8 + 1 + 2;
constexpr std::uint64_t kCompactAbove = 1 << 20;  // an acknowledged log longer than this is emptied

std::uint32_t fnv1a(const char* p, std::size_t n) {
  std::uint32_t h = 2166136261u;
  for (std::size_t i = 0; i < n; ++i) h = (h ^ static_cast<unsigned char>(p[i])) * 16777619u;
  return h;
}

template <class T>
void put(std::string& out, T v) {
  out.append(reinterpret_cast<const char*>(&v), sizeof v);
}

template <class T>
T get(const char* p) {
  T v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

std::string encode(const QueuedMessage& m) {
  std::string body;
  put<std::uint64_t>(body, m.seq);
  put<std::uint8_t>(body, m.retain ? 1 : 0);
  put<std::uint16_t>(body, static_cast<std::uint16_t>(m.topic.size()));
  body += m.topic;
  body += m.payload;
  std::string rec;
  put<std::uint32_t>(rec, static_cast<std::uint32_t>(body.size()));
  rec += body;
  put<std::uint32_t>(rec, fnv1a(body.data(), body.size()));
  return rec;
}

std::string read_all(int fd) {
  std::string out;
  char buf[65536];
  for (off_t at = 0;;) {
    const ssize_t n = ::pread(fd, buf, sizeof buf, at);
    if (n <= 0) break;
    out.append(buf, static_cast<std::size_t>(n));
    at += n;
  }
  return out;
}

int open_file(const std::filesystem::path& p) {
  const int fd = ::open(p.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0640);
  if (fd < 0) throw std::runtime_error(fmt::format("{}: cannot open the MQTT queue: {}", p.string(), std::strerror(errno)));
  return fd;
}

}  // namespace

DurableQueue::DurableQueue(std::filesystem::path folder, std::uint64_t max_bytes) : max_bytes_(max_bytes) {
  std::error_code ec;
  std::filesystem::create_directories(folder, ec);
  if (ec) throw std::runtime_error(fmt::format("{}: cannot create the MQTT queue's folder: {}", folder.string(), ec.message()));
  log_path_ = folder / "queue.log";
  ack_path_ = folder / "queue.ack";
  log_fd_ = open_file(log_path_);
  ack_fd_ = open_file(ack_path_);
  load();
}

DurableQueue::~DurableQueue() {
  ::close(log_fd_);
  ::close(ack_fd_);
}

void DurableQueue::load() {
  char mark[16] = {};
  if (::pread(ack_fd_, mark, sizeof mark, 0) == static_cast<ssize_t>(sizeof mark)) {
    acked_offset_ = get<std::uint64_t>(mark);
    acked_seq_ = get<std::uint64_t>(mark + 8);
  }
  const std::string log = read_all(log_fd_);
  std::uint64_t at = 0, last_seq = acked_seq_;
  while (at + kHeader <= log.size()) {
    const std::uint32_t len = get<std::uint32_t>(log.data() + at);
    if (len < kBodyFixed || at + kHeader + len + kTrailer > log.size()) break;
    const char* body = log.data() + at + kHeader;
    if (get<std::uint32_t>(body + len) != fnv1a(body, len)) break;
    QueuedMessage m;
    m.seq = get<std::uint64_t>(body);
    m.retain = get<std::uint8_t>(body + 8) != 0;
    const std::uint16_t topic_len = get<std::uint16_t>(body + 9);
    if (kBodyFixed + topic_len > len) break;
    m.topic.assign(body + kBodyFixed, topic_len);
    m.payload.assign(body + kBodyFixed + topic_len, len - kBodyFixed - topic_len);
    at += kHeader + len + kTrailer;
    last_seq = std::max(last_seq, m.seq);
    if (at > acked_offset_) {
      pending_bytes_ += m.topic.size() + m.payload.size();
      pending_.push_back({std::move(m), at});
    }
  }
  if (at < log.size()) {
    plc_io::logger("mqtt")->warn("{}: {} bytes cut short at its end (a crash while writing): dropped", log_path_.string(),
                                 log.size() - at);
    if (::ftruncate(log_fd_, static_cast<off_t>(at)) != 0)
      throw std::runtime_error(fmt::format("{}: cannot truncate: {}", log_path_.string(), std::strerror(errno)));
  }
  log_size_ = at;
  acked_offset_ = std::min(acked_offset_, log_size_);
  next_seq_ = last_seq + 1;
}

void DurableQueue::append(std::vector<QueuedMessage>& messages) {
  if (messages.empty()) return;
  std::string out;
  for (QueuedMessage& m : messages) {
    m.seq = next_seq_++;
    out += encode(m);
  }
  if (::pwrite(log_fd_, out.data(), out.size(), static_cast<off_t>(log_size_)) != static_cast<ssize_t>(out.size()) ||
      ::fdatasync(log_fd_) != 0)
    throw std::runtime_error(fmt::format("{}: cannot append: {}", log_path_.string(), std::strerror(errno)));
  for (QueuedMessage& m : messages) {
    log_size_ += encode(m).size();
    pending_bytes_ += m.topic.size() + m.payload.size();
    pending_.push_back({std::move(m), log_size_});
  }
  // Full: the oldest give way (a broker gone for days must not fill the disk).
  while (pending_bytes_ > max_bytes_ && pending_.size() > 1) {
    pop_front();
    ++dropped_;
  }
}

void DurableQueue::pop_front() {
  const Entry& e = pending_.front();
  acked_offset_ = e.end_offset;
  acked_seq_ = e.message.seq;
  pending_bytes_ -= e.message.topic.size() + e.message.payload.size();
  pending_.pop_front();
  mark_dirty_ = true;
}

void DurableQueue::write_mark() {
  std::string mark;
  put<std::uint64_t>(mark, acked_offset_);
  put<std::uint64_t>(mark, acked_seq_);
  if (::pwrite(ack_fd_, mark.data(), mark.size(), 0) != static_cast<ssize_t>(mark.size()) || ::fdatasync(ack_fd_) != 0)
    throw std::runtime_error(fmt::format("{}: cannot write: {}", ack_path_.string(), std::strerror(errno)));
}

void DurableQueue::sync_ack() {
  if (!mark_dirty_) return;
  mark_dirty_ = false;
  // All acknowledged and the log grown: empty it, then the mark (a crash between leaves a mark past
  // the end, which load() takes as all acknowledged).
  if (pending_.empty() && log_size_ > kCompactAbove) {
    if (::ftruncate(log_fd_, 0) != 0 || ::fdatasync(log_fd_) != 0)
      throw std::runtime_error(fmt::format("{}: cannot empty: {}", log_path_.string(), std::strerror(errno)));
    log_size_ = acked_offset_ = 0;
  }
  write_mark();
}

}  // namespace cell::services
