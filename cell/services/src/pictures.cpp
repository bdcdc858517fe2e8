#include "cell/services/pictures.hpp"

#include <fcntl.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <iterator>
#include <stdexcept>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "plc_io/log.hpp"

namespace cell::services {
namespace {

enum Kind : int { clip_kind = 0, reject_kind = 1, accepted_kind = 2 };

bool write_all(int fd, std::span<const unsigned char> bytes) {
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    done += static_cast<std::size_t>(n);
  }
  return true;
}

// Whole or not at all under its name: written beside it, then renamed. Not synced: a picture is
// not a record, and a crash may lose the last ones.
bool write_file_atomically(const std::filesystem::path& path, std::span<const unsigned char> bytes) {
  const std::string tmp = path.string() + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return false;
  const bool ok = write_all(fd, bytes);
  const int saved = errno;
  if (::close(fd) != 0 || !ok || ::rename(tmp.c_str(), path.c_str()) != 0) {
    ::unlink(tmp.c_str());
    errno = ok ? errno : saved;
    return false;
  }
  return true;
}

std::uint64_t statvfs_free_bytes(const std::filesystem::path& folder) {
  struct statvfs s{};
  if (::statvfs(folder.c_str(), &s) != 0) return 0;
  return static_cast<std::uint64_t>(s.f_bavail) * s.f_frsize;
}

// r-SEQ.jpg, a-SEQ.jpg, c-SEQ.mjpeg: the record and the kind; nothing for other files.
std::optional<std::pair<std::uint64_t, int>> key_of(const std::string& name) {
  if (name.size() < 3 || name[1] != '-') return std::nullopt;
  const int kind = name[0] == 'c' ? clip_kind : name[0] == 'r' ? reject_kind : name[0] == 'a' ? accepted_kind : -1;
  if (kind < 0) return std::nullopt;
  const std::string ext = kind == clip_kind ? ".mjpeg" : ".jpg";
  if (name.size() <= 2 + ext.size() || name.compare(name.size() - ext.size(), ext.size(), ext) != 0) return std::nullopt;
  const std::string digits = name.substr(2, name.size() - 2 - ext.size());
  if (digits.empty() || digits.find_first_not_of("0123456789") != std::string::npos) return std::nullopt;
  return std::pair(std::stoull(digits), kind);
}

// The frame's sequence and exposure go into a comment segment after SOI: a clip explains itself.
std::vector<unsigned char> with_comment(const std::vector<unsigned char>& jpeg, const std::string& text) {
  if (jpeg.size() < 2) return jpeg;
  const std::size_t len = text.size() + 2;
  std::vector<unsigned char> out;
  out.reserve(jpeg.size() + len + 2);
  out.insert(out.end(), jpeg.begin(), jpeg.begin() + 2);
  out.push_back(0xFF);
  out.push_back(0xFE);
  out.push_back(static_cast<unsigned char>(len >> 8));
  out.push_back(static_cast<unsigned char>(len & 0xFF));
  out.insert(out.end(), text.begin(), text.end());
  out.insert(out.end(), jpeg.begin() + 2, jpeg.end());
  return out;
}

cv::Rect rect_of(const BoxPx& b) {
  return cv::Rect(cvRound(b.x), cvRound(b.y), std::max(1, cvRound(b.width)), std::max(1, cvRound(b.height)));
}

void label(cv::Mat& img, const std::string& text, int line, const cv::Scalar& colour) {
  const int base_y = 18 + 18 * line;
  int baseline = 0;
  const cv::Size size = cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, 0.5, 1, &baseline);
  cv::rectangle(img, cv::Rect(4, base_y - size.height - 4, size.width + 6, size.height + baseline + 6),
                cv::Scalar(0, 0, 0), cv::FILLED);
  cv::putText(img, text, cv::Point(7, base_y), cv::FONT_HERSHEY_SIMPLEX, 0.5, colour, 1, cv::LINE_AA);
}

// The part as maintenance looks at it: the outline where the template was found, the defects,
// and the verdict with its figures.
cv::Mat annotated(const cv::Mat& gray, const PartView& p) {
  cv::Mat img;
  cv::cvtColor(gray, img, cv::COLOR_GRAY2BGR);
  const bool accept = p.event.verdict.accept;
  const cv::Scalar verdict_colour = accept ? cv::Scalar(60, 200, 60) : cv::Scalar(40, 40, 230);
  if (p.outline) cv::rectangle(img, rect_of(*p.outline), verdict_colour, 2);
  for (const DefectRecord& d : p.defects) cv::rectangle(img, rect_of(d.box), cv::Scalar(0, 200, 255), 2);
  const std::string verdict = accept ? "accept" : std::string("reject: ") + line::to_string(p.event.verdict.reason);
  label(img, fmt::format("#{} {} {}", p.seq, p.recipe, verdict), 0, verdict_colour);
  if (p.event.verdict.reason == line::Reason::not_inspected && !p.outline) {
    label(img, "not inspected: the part's last view", 1, cv::Scalar(255, 255, 255));
  } else {
    label(img, fmt::format("score {:.3f}  angle {:.1f} deg  {:.1f} x {:.1f} mm", p.event.score, p.event.angle_deg,
                           p.event.size_along_mm, p.event.size_across_mm), 1, cv::Scalar(255, 255, 255));
    if (!p.defects.empty())
      label(img, fmt::format("{} defect(s), {:.1f} mm2", p.defects.size(), p.event.defect_area_mm2), 2,
            cv::Scalar(0, 200, 255));
  }
  return img;
}

}  // namespace

PictureConfig picture_config_of(const RecordsConfig& r) {
  PictureConfig c;
  c.folder = pictures_folder_of(r);
  c.accepted_every = r.accepted_picture_every;
  c.clip_before_s = r.clip_before_s;
  c.clip_after_s = r.clip_after_s;
  c.clip_max_s = r.clip_max_s;
  c.budget_bytes = static_cast<std::uint64_t>(r.picture_budget_mb * 1048576.0);
  c.keep_last_rejects = r.keep_last_rejects;
  c.min_free_bytes = static_cast<std::uint64_t>(r.min_free_disk_mb * 1048576.0);
  c.jpeg_quality = r.jpeg_quality;
  return c;
}

std::vector<MjpegFrame> read_mjpeg(const std::filesystem::path& clip) {
  std::ifstream in(clip, std::ios::binary);
  const std::vector<unsigned char> bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  std::vector<MjpegFrame> out;
  std::size_t i = 0;
  while (i + 4 <= bytes.size() && bytes[i] == 0xFF && bytes[i + 1] == 0xD8) {
    MjpegFrame f;
    if (bytes[i + 2] == 0xFF && bytes[i + 3] == 0xFE && i + 6 <= bytes.size()) {
      const std::size_t len = (std::size_t{bytes[i + 4]} << 8) | bytes[i + 5];
      if (i + 4 + len <= bytes.size()) f.comment.assign(bytes.begin() + static_cast<std::ptrdiff_t>(i + 6),
                                                        bytes.begin() + static_cast<std::ptrdiff_t>(i + 4 + len));
    }
    // Entropy-coded data stuffs every 0xFF, so the first FF D9 ends the image.
    std::size_t end = i + 2;
    while (end + 1 < bytes.size() && !(bytes[end] == 0xFF && bytes[end + 1] == 0xD9)) ++end;
    if (end + 1 >= bytes.size()) break;  // cut short: left out
    f.jpeg.assign(bytes.begin() + static_cast<std::ptrdiff_t>(i), bytes.begin() + static_cast<std::ptrdiff_t>(end + 2));
    out.push_back(std::move(f));
    i = end + 2;
  }
  return out;
}

Pictures::Pictures(PictureConfig config) : config_(std::move(config)) {
  if (!config_.write_file) config_.write_file = write_file_atomically;
  if (!config_.append) config_.append = write_all;
  if (!config_.free_bytes) config_.free_bytes = statvfs_free_bytes;
  std::error_code ec;
  std::filesystem::create_directories(config_.folder, ec);
  if (ec || !std::filesystem::is_directory(config_.folder))
    throw std::runtime_error(fmt::format("records pictures folder {}: cannot make it: {}", config_.folder.string(),
                                         ec ? ec.message() : "not a folder"));
  take_stock();
  writer_ = std::thread([this] { run(); });
}

Pictures::~Pictures() {
  {
    std::lock_guard lock(mutex_);
    queue_.push_back(Item{});
    stopping_ = true;
  }
  wake_.notify_all();
  writer_.join();
}

// What an earlier run left: every file counts against the budget; a clip a crash left growing
// keeps its name; the newest rejects are protected.
void Pictures::take_stock() {
  for (const auto& entry : std::filesystem::directory_iterator(config_.folder)) {
    std::string name = entry.path().filename().string();
    if (name.ends_with(".tmp")) {
      std::filesystem::remove(entry.path());
      continue;
    }
    std::filesystem::path path = entry.path();
    if (name.ends_with(".mjpeg.part")) {
      name.resize(name.size() - 5);
      std::filesystem::path whole = config_.folder / name;
      std::error_code ec;
      std::filesystem::rename(path, whole, ec);
      if (!ec) path = whole;
    }
    const auto key = key_of(name);
    if (!key) continue;
    const std::uint64_t bytes = std::filesystem::file_size(path);
    files_[*key] = {path, bytes};
    bytes_ += bytes;
  }
  for (auto it = files_.rbegin(); it != files_.rend(); ++it)
    if (it->first.second == reject_kind && last_rejects_.size() < static_cast<std::size_t>(config_.keep_last_rejects))
      last_rejects_.push_front(it->first.first);
  // A reject's clip began before it: the newest clip not after the oldest protected reject.
  if (!last_rejects_.empty()) {
    for (auto it = files_.rbegin(); it != files_.rend(); ++it) {
      if (it->first.second == clip_kind && it->first.first <= last_rejects_.front()) {
        last_rejects_.front() = it->first.first;
        break;
      }
    }
  }
  std::lock_guard lock(mutex_);
  stats_.bytes = bytes_;
  stats_.files = files_.size();
}

bool Pictures::push(Item item, bool droppable) {
  if (droppable && queue_.size() >= config_.queue_items) {
    ++stats_.dropped_queue;
    return false;
  }
  queue_.push_back(std::move(item));
  return true;
}

void Pictures::on_frame(const camera::Frame& frame) {
  {
    std::lock_guard lock(mutex_);
    // The writer closes the open clip on the first frame past its window: so does the plan.
    if (!plan_clip_.empty() && frame.exposure > plan_until_) plan_clip_.clear();
    if (!push(Item{Item::Kind::frame, FrameItem{frame.image, frame.exposure, frame.sequence}, nullptr, {}}, true)) return;
  }
  wake_.notify_one();
}

std::string Pictures::plan_clip(plc_io::TimeNs at, std::uint64_t seq) {
  const plc_io::TimeNs before = plc_io::ns_from_s(config_.clip_before_s), after = plc_io::ns_from_s(config_.clip_after_s);
  if (before + after <= 0) return "";
  // An event while a clip is open (no frame has passed its window yet) extends it, up to the
  // longest clip.
  if (!plan_clip_.empty() && at + after - plan_from_ <= plc_io::ns_from_s(config_.clip_max_s)) {
    plan_until_ = std::max(plan_until_, at + after);
    push(Item{Item::Kind::clip, {}, nullptr, ClipItem{{}, plan_from_, plan_until_}}, false);
    return plan_clip_;
  }
  plan_clip_ = (config_.folder / fmt::format("c-{:012}.mjpeg", seq)).string();
  plan_from_ = at - before;
  plan_until_ = at + after;
  push(Item{Item::Kind::clip, {}, nullptr, ClipItem{plan_clip_, plan_from_, plan_until_}}, false);
  return plan_clip_;
}

PicturePlan Pictures::on_part(PartView part) {
  PicturePlan plan;
  const bool reject = !part.event.verdict.accept;
  if (!reject && (config_.accepted_every <= 0 || ++accepted_seen_ % static_cast<std::uint64_t>(config_.accepted_every) != 0))
    return plan;
  {
    std::lock_guard lock(mutex_);
    const auto file = config_.folder / fmt::format("{}-{:012}.jpg", reject ? 'r' : 'a', part.seq);
    if (reject) plan.clip = plan_clip(part.event.capture_time, part.seq);
    auto job = std::make_unique<PictureItem>(PictureItem{std::move(part), file});
    if (push(Item{Item::Kind::picture, {}, std::move(job), {}}, !reject)) plan.picture = file.string();
  }
  wake_.notify_one();
  return plan;
}

std::string Pictures::on_fault(plc_io::TimeNs at, std::uint64_t next_seq) {
  std::string clip;
  {
    std::lock_guard lock(mutex_);
    clip = plan_clip(at, next_seq);
  }
  wake_.notify_one();
  return clip;
}

void Pictures::end_of_stream() {
  {
    std::lock_guard lock(mutex_);
    push(Item{}, false);
    plan_clip_.clear();
  }
  wake_.notify_one();
}

void Pictures::flush() {
  std::unique_lock lock(mutex_);
  idle_.wait(lock, [&] { return queue_.empty() && !busy_; });
}

PictureStats Pictures::stats() const {
  std::lock_guard lock(mutex_);
  return stats_;
}

void Pictures::run() {
  for (;;) {
    Item item;
    {
      std::unique_lock lock(mutex_);
      busy_ = false;
      if (queue_.empty()) idle_.notify_all();
      wake_.wait(lock, [&] { return !queue_.empty() || stopping_; });
      if (queue_.empty()) return;
      item = std::move(queue_.front());
      queue_.pop_front();
      busy_ = true;
    }
    handle(item);
  }
}

void Pictures::handle(Item& item) {
  switch (item.kind) {
    case Item::Kind::frame: return handle(item.frame);
    case Item::Kind::picture: return handle(*item.picture);
    case Item::Kind::clip: return handle(item.clip);
    case Item::Kind::end: return end_clips();
  }
}

void Pictures::handle(FrameItem& f) {
  // Enough history for a clip's lead-in and for the last view of a part judged without one.
  const plc_io::TimeNs keep = plc_io::ns_from_s(std::max(config_.clip_before_s, 1.0)) + plc_io::ns_from_ms(500);
  while (!ring_.empty() && ring_.front().exposure < f.exposure - keep) ring_.pop_front();
  ring_.push_back(f);
  if (!clip_) return;
  if (f.exposure > clip_->until) {
    close_clip();
    return;
  }
  write_clip_frame(f);
}

bool Pictures::room_on_disk() { return config_.free_bytes(config_.folder) >= config_.min_free_bytes; }

void Pictures::handle(PictureItem& p) {
  const bool reject = !p.part.event.verdict.accept;
  cv::Mat image = p.part.image;
  if (image.empty()) {
    // Judged without an inspection (it left the view unjudged): its last view, from the ring.
    for (auto it = ring_.rbegin(); it != ring_.rend(); ++it)
      if (it->exposure <= p.part.event.capture_time) {
        image = it->image;
        break;
      }
    if (image.empty() && !ring_.empty()) image = ring_.back().image;
  }
  if (image.empty()) return;
  enforce_budget();
  const bool over_budget = bytes_ >= config_.budget_bytes;
  if (!reject && over_budget) {
    std::lock_guard lock(mutex_);
    ++stats_.dropped_budget;
    return;
  }
  std::vector<unsigned char> jpeg;
  cv::imencode(".jpg", annotated(image, p.part), jpeg, {cv::IMWRITE_JPEG_QUALITY, config_.jpeg_quality});
  // The disk without the lock: the frame thread never waits for it.
  const bool written = room_on_disk() && config_.write_file(p.file, jpeg);
  std::lock_guard lock(mutex_);
  if (!written) {
    ++stats_.dropped_disk_full;
    return;
  }
  ++stats_.pictures_written;
  stored(p.file, jpeg.size());
  if (reject) {
    const std::uint64_t clip_seq = clip_ ? key_of(clip_->file.filename().string())->first : p.part.seq;
    last_rejects_.push_back(std::min(clip_seq, p.part.seq));
    while (last_rejects_.size() > static_cast<std::size_t>(std::max(config_.keep_last_rejects, 0))) last_rejects_.pop_front();
  }
}

void Pictures::handle(ClipItem& c) {
  if (c.file.empty()) {
    if (clip_) clip_->until = c.until;
    return;
  }
  close_clip();
  OpenClip open;
  open.file = c.file;
  open.until = c.until;
  const std::string growing = c.file.string() + ".part";
  open.fd = ::open(growing.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  open.failed = open.fd < 0;
  clip_ = open;
  // The lead-in: what the ring holds from the window's start.
  for (const FrameItem& f : ring_)
    if (f.exposure >= c.from) write_clip_frame(f);
}

void Pictures::end_clips() {
  close_clip();
  ring_.clear();
}

void Pictures::write_clip_frame(const FrameItem& f) {
  if (clip_->failed) return;
  std::vector<unsigned char> jpeg;
  cv::imencode(".jpg", f.image, jpeg, {cv::IMWRITE_JPEG_QUALITY, config_.jpeg_quality});
  jpeg = with_comment(jpeg, fmt::format("cell frame {} exposure_ns {}", f.sequence, f.exposure));
  const bool written = room_on_disk() && config_.append(clip_->fd, jpeg);
  std::lock_guard lock(mutex_);
  if (!written) {
    // A full disk ends the clip with the frames it has.
    ++stats_.dropped_disk_full;
    clip_->failed = true;
    return;
  }
  ++stats_.clip_frames_written;
  clip_->bytes += jpeg.size();
}

void Pictures::close_clip() {
  if (!clip_) return;
  const std::string growing = clip_->file.string() + ".part";
  if (clip_->fd >= 0) ::close(clip_->fd);
  if (clip_->bytes == 0) {
    ::unlink(growing.c_str());
  } else if (::rename(growing.c_str(), clip_->file.c_str()) == 0) {
    std::lock_guard lock(mutex_);
    ++stats_.clips_written;
    stored(clip_->file, clip_->bytes);
  }
  clip_.reset();
  enforce_budget();
}

void Pictures::stored(const std::filesystem::path& path, std::uint64_t bytes) {
  const auto key = key_of(path.filename().string());
  if (!key) return;
  auto [it, fresh] = files_.try_emplace(*key, Stored{path, 0});
  bytes_ = bytes_ - it->second.bytes + bytes;
  it->second.bytes = bytes;
  stats_.bytes = bytes_;
  stats_.files = files_.size();
}

// Oldest first, down to the budget, stopping at the files of the last N rejects.
void Pictures::enforce_budget() {
  std::lock_guard lock(mutex_);
  const std::uint64_t protected_from = last_rejects_.empty() ? UINT64_MAX : last_rejects_.front();
  while (bytes_ > config_.budget_bytes && !files_.empty()) {
    const auto it = files_.begin();
    if (it->first.first >= protected_from) break;
    if (clip_ && it->second.path == clip_->file) break;
    std::error_code ec;
    std::filesystem::remove(it->second.path, ec);
    bytes_ -= it->second.bytes;
    files_.erase(it);
    ++stats_.files_removed;
  }
  stats_.bytes = bytes_;
  stats_.files = files_.size();
}

}  // namespace cell::services
