#pragma once
// Pictures of what the cell judged (docs/records.md): a JPEG of every rejected part, and of every
// Nth accepted one, with the match outline, the score and the defect boxes drawn; and, as the
// seed's DVR records around an intrusion, a motion-JPEG clip from a few seconds before to a few
// after each reject or fault, from a ring of recent frames. Rejects close together share one clip.
// Everything is written by the pictures' own thread: the frame thread only shares each frame's
// image (no copy) and queues a job, never waiting. A disk budget removes the oldest files first,
// but never the pictures and clips of the last N rejects; a disk short of its reserve drops
// pictures (counted), so the records never lack room.
//
// File names sort by the record they belong to: r-SEQ.jpg (a reject), a-SEQ.jpg (an accepted
// sample), c-SEQ.mjpeg (a clip, named by the first record or, for a fault, the next one). A clip
// is written as NAME.part while it grows; a clip left so by a crash is kept under its name when
// the pictures start again (every whole frame in it is readable: motion-JPEG frames stand alone).
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>

#include "cell/camera/camera.hpp"
#include "cell/services/event_store.hpp"
#include "cell/services/records_config.hpp"

namespace cell::services {

struct PictureConfig {
  std::filesystem::path folder;
  int accepted_every = 100;  // 0: no accepted samples
  double clip_before_s = 2.0, clip_after_s = 2.0, clip_max_s = 30.0;  // 0 + 0: no clips
  std::uint64_t budget_bytes = 2048ull << 20;
  int keep_last_rejects = 200;
  std::uint64_t min_free_bytes = 256ull << 20;
  int jpeg_quality = 85;
  std::size_t queue_items = 512;  // frames and jobs waiting for the writer; past it they are dropped
  // The disk, replaceable by a test (a full disk): write a whole file, append to an open one, and
  // the free space of the folder's file system. Writes return false (errno set) when they fail.
  std::function<bool(const std::filesystem::path&, std::span<const unsigned char>)> write_file;
  std::function<bool(int fd, std::span<const unsigned char>)> append;
  std::function<std::uint64_t(const std::filesystem::path&)> free_bytes;
};

PictureConfig picture_config_of(const RecordsConfig& records);

struct PictureStats {
  std::uint64_t pictures_written = 0;
  std::uint64_t clips_written = 0;        // closed clips
  std::uint64_t clip_frames_written = 0;
  std::uint64_t dropped_disk_full = 0;    // pictures and clip frames the disk (or its reserve) had no room for
  std::uint64_t dropped_queue = 0;        // frames and jobs dropped: the writer was behind
  std::uint64_t dropped_budget = 0;       // accepted samples not written: the budget is all protected rejects
  std::uint64_t files_removed = 0;        // by the budget, oldest first
  std::uint64_t bytes = 0;                // pictures and clips on disk now
  std::uint64_t files = 0;
};

// What the frame thread knows of a judged part when its verdict is given.
struct PartView {
  std::uint64_t seq = 0;   // its record
  PartEvent event;
  std::string recipe;
  std::vector<DefectRecord> defects;
  std::optional<BoxPx> outline;
  cv::Mat image;           // the frame it was judged in (shared); empty: the ring's frame at its capture
};

struct PicturePlan {
  std::string picture, clip;  // the files it will have ("" for none)
};

// One frame of a motion-JPEG clip: its comment (the frame's sequence and exposure) and its JPEG.
struct MjpegFrame {
  std::string comment;
  std::vector<unsigned char> jpeg;
};
// Splits a clip into its frames (a frame cut short at the end is left out).
std::vector<MjpegFrame> read_mjpeg(const std::filesystem::path& clip);

class Pictures {
 public:
  // Creates the folder if needed and takes stock of what it holds. Throws std::runtime_error naming
  // the folder when it cannot be made.
  explicit Pictures(PictureConfig config);
  ~Pictures();  // writes what is queued, closes the clip, stops
  Pictures(const Pictures&) = delete;
  Pictures& operator=(const Pictures&) = delete;

  // The frame thread. Each frame is shared into the ring (clips, and pictures of parts judged
  // without an inspection); a judged part gets its files planned (named now, written later).
  void on_frame(const camera::Frame& frame);
  PicturePlan on_part(PartView part);
  // A clip around a fault at `at` (the line's clock); its path.
  std::string on_fault(plc_io::TimeNs at, std::uint64_t next_seq);
  // The line's clock ends (a batch of the simulated line, or the run): the open clip closes with
  // the frames it has, and the ring empties.
  void end_of_stream();
  // Waits until everything queued is written.
  void flush();

  PictureStats stats() const;
  const std::filesystem::path& folder() const { return config_.folder; }

 private:
  struct FrameItem {
    cv::Mat image;
    plc_io::TimeNs exposure;
    std::uint64_t sequence;
  };
  struct PictureItem {
    PartView part;
    std::filesystem::path file;
  };
  struct ClipItem {
    std::filesystem::path file;  // empty: extend the open clip
    plc_io::TimeNs from, until;
  };
  // One thing for the writer, in the order the frame thread saw it. (Not a std::variant: GCC 12
  // takes its moves for reads of uninitialised members.)
  struct Item {
    enum class Kind { frame, picture, clip, end } kind = Kind::end;
    FrameItem frame{};
    std::unique_ptr<PictureItem> picture;
    ClipItem clip{};
  };
  struct Stored {
    std::filesystem::path path;
    std::uint64_t bytes;
  };
  struct OpenClip {
    std::filesystem::path file;
    int fd = -1;
    plc_io::TimeNs until = 0;
    std::uint64_t bytes = 0;
    bool failed = false;
  };

  bool push(Item item, bool droppable);  // caller holds mutex_
  std::string plan_clip(plc_io::TimeNs at, std::uint64_t seq);  // caller holds mutex_
  void run();
  void handle(Item& item);
  void handle(FrameItem& f);
  void handle(PictureItem& p);
  void handle(ClipItem& c);
  void end_clips();
  void write_clip_frame(const FrameItem& f);
  void close_clip();
  bool room_on_disk();
  void stored(const std::filesystem::path& path, std::uint64_t bytes);  // caller holds mutex_
  void enforce_budget();
  void take_stock();

  PictureConfig config_;
  mutable std::mutex mutex_;
  std::condition_variable wake_, idle_;
  std::deque<Item> queue_;
  bool busy_ = false, stopping_ = false;
  std::uint64_t accepted_seen_ = 0;      // frame thread
  // The clip being planned (frame thread): its name and the window it covers.
  std::string plan_clip_;
  plc_io::TimeNs plan_from_ = 0, plan_until_ = 0;
  PictureStats stats_;                   // guarded by mutex_

  // The writer's own.
  std::deque<FrameItem> ring_;
  std::optional<OpenClip> clip_;
  std::map<std::pair<std::uint64_t, int>, Stored> files_;  // by (record, kind): oldest first
  std::deque<std::uint64_t> last_rejects_;                 // their records, newest last
  std::uint64_t bytes_ = 0;
  std::thread writer_;
};

}  // namespace cell::services
