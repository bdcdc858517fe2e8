#pragma once
// Peers for the pan/tilt drivers' tests: a pseudo-terminal pair (the driver opens the slave end
// as its serial port), a Pelco-D head and a Maestro servo controller on the master end, each on a
// thread of its own. Written from the protocols, not from the drivers: they decode every byte,
// check every checksum or end point, move with finite speed in a virtual time the test sets, and
// answer position queries.
#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace pan_tilt_test {

class PtyPair {
 public:
  PtyPair() {
    char name[128] = {};
    if (::openpty(&master_, &slave_, name, nullptr, nullptr) != 0) return;
    slave_path_ = name;
    ::fcntl(master_, F_SETFL, O_NONBLOCK);
  }
  ~PtyPair() {
    if (master_ >= 0) ::close(master_);
    if (slave_ >= 0) ::close(slave_);  // kept open so the master never sees a hang-up
  }
  PtyPair(const PtyPair&) = delete;
  PtyPair& operator=(const PtyPair&) = delete;
  bool ok() const { return master_ >= 0 && !slave_path_.empty(); }
  int master() const { return master_; }
  const std::string& slave_path() const { return slave_path_; }

 private:
  int master_ = -1, slave_ = -1;
  std::string slave_path_;
};

// Reads the master end on a thread and hands every byte to `on_bytes`; what it returns is written
// back.
class PeerThread {
 public:
  template <class F>
  void start(int fd, F on_bytes) {
    fd_ = fd;
    thread_ = std::thread([this, on_bytes]() mutable {
      std::vector<std::uint8_t> in;
      while (!stop_) {
        pollfd p{fd_, POLLIN, 0};
        if (::poll(&p, 1, 5) <= 0) continue;
        std::uint8_t buf[256];
        const ssize_t n = ::read(fd_, buf, sizeof buf);
        if (n <= 0) continue;
        in.insert(in.end(), buf, buf + n);
        const std::vector<std::uint8_t> out = on_bytes(in);
        if (!out.empty()) (void)!::write(fd_, out.data(), out.size());
      }
    });
  }
  ~PeerThread() { stop(); }
  void stop() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }

 private:
  int fd_ = -1;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

// One axis moving at a finite speed towards its target, or jogging, in the peer's virtual time.
struct PeerAxis {
  double from = 0.0, target = 0.0, since = 0.0, speed = 1.0, jog = 0.0;
  double at(double t) const {
    const double dt = std::max(0.0, t - since);
    if (jog != 0.0) return from + jog * dt;
    const double d = target - from, moved = speed * dt;
    return std::abs(d) <= moved ? target : from + std::copysign(moved, d);
  }
  void go(double t, double to, double v) {
    from = at(t), since = t, target = to, speed = v, jog = 0.0;
  }
  void run(double t, double v) {
    from = at(t), since = t, jog = v;
  }
};

// A Pelco-D head: address, a positioning speed, a jog speed at byte 0x3F. Angles in its own
// 0-359.99 degree units.
class PelcoPeer {
 public:
  struct Received {
    std::uint8_t cmd2;
    int word;
  };

  PelcoPeer(int fd, std::uint8_t address, double slew_deg_s, double jog_max_deg_s)
      : address_(address), slew_(slew_deg_s), jog_max_(jog_max_deg_s) {
    thread_.start(fd, [this](std::vector<std::uint8_t>& in) { return on_bytes(in); });
  }
  ~PelcoPeer() { thread_.stop(); }

  std::atomic<double> now_s{0.0};
  std::atomic<bool> mute{false};
  std::atomic<bool> corrupt_replies{false};

  std::vector<Received> received() const {
    std::lock_guard l(m_);
    return received_;
  }
  int frames() const { return frames_; }
  int bad_checksums() const { return bad_; }
  // Where the head is at t, in its own degrees (0-360).
  double pan_at(double t) const {
    std::lock_guard l(m_);
    return wrap360(pan_.at(t));
  }
  double tilt_at(double t) const {
    std::lock_guard l(m_);
    return wrap360(tilt_.at(t));
  }

  static std::uint8_t sum(const std::uint8_t* f) {
    return static_cast<std::uint8_t>((f[1] + f[2] + f[3] + f[4] + f[5]) & 0xFF);
  }

 private:
  static double wrap360(double d) {
    d = std::fmod(d, 360.0);
    return d < 0 ? d + 360.0 : d;
  }
  // The nearer way round to a target in the head's 0-360 degrees.
  static double nearest(double current, double target_deg) {
    double d = std::fmod(target_deg - current, 360.0);
    if (d > 180) d -= 360;
    if (d < -180) d += 360;
    return current + d;
  }

  std::vector<std::uint8_t> on_bytes(std::vector<std::uint8_t>& in) {
    std::vector<std::uint8_t> out;
    std::size_t i = 0;
    while (i + 7 <= in.size()) {
      if (in[i] != 0xFF) {
        ++i;
        continue;
      }
      const std::uint8_t* f = &in[i];
      if (sum(f) != f[6]) {
        ++bad_;
        ++i;  // resync on the next sync byte
        continue;
      }
      ++frames_;
      handle(f, out);
      i += 7;
    }
    in.erase(in.begin(), in.begin() + static_cast<long>(i));
    return out;
  }

  void handle(const std::uint8_t* f, std::vector<std::uint8_t>& out) {
    if (f[1] != address_) return;
    const double t = now_s.load();
    const int word = (f[4] << 8) | f[5];
    std::lock_guard l(m_);
    if (f[2] == 0x00 && (f[3] == 0x4B || f[3] == 0x4D)) {
      received_.push_back({f[3], word});
      PeerAxis& a = f[3] == 0x4B ? pan_ : tilt_;
      a.go(t, nearest(a.at(t), word / 100.0), slew_);
    } else if (f[2] == 0x00 && (f[3] == 0x51 || f[3] == 0x53)) {
      if (mute) return;
      const double deg = wrap360((f[3] == 0x51 ? pan_ : tilt_).at(t));
      const int w = static_cast<int>(std::lround(deg * 100.0)) % 36000;
      std::array<std::uint8_t, 7> r{0xFF, address_, 0x00, static_cast<std::uint8_t>(f[3] + 8),
                                    static_cast<std::uint8_t>(w >> 8), static_cast<std::uint8_t>(w & 0xFF), 0};
      r[6] = sum(r.data());
      if (corrupt_replies) r[6] ^= 0x5A;
      out.insert(out.end(), r.begin(), r.end());
    } else if (f[2] == 0x00 && (f[3] & 0x01) == 0) {  // a move (or stop): direction bits, speeds
      received_.push_back({f[3], word});
      const double pan_v = f[4] / 63.0 * jog_max_, tilt_v = f[5] / 63.0 * jog_max_;
      pan_.run(t, (f[3] & 0x02) ? pan_v : (f[3] & 0x04) ? -pan_v : 0.0);
      tilt_.run(t, (f[3] & 0x08) ? tilt_v : (f[3] & 0x10) ? -tilt_v : 0.0);
    }
  }

  std::uint8_t address_;
  double slew_, jog_max_;
  mutable std::mutex m_;
  PeerAxis pan_, tilt_;
  std::vector<Received> received_;
  std::atomic<int> frames_{0}, bad_{0};
  PeerThread thread_;
};

// A Maestro servo controller in the compact protocol, with each channel's allowed end points
// (quarter microseconds); it counts every target outside them.
class MaestroPeer {
 public:
  struct Channel {
    int min_q = 2000, max_q = 9600;  // 500..2400 us
    int target_q = 0, speed = 0, accel = 0;
    PeerAxis motion;  // in quarter microseconds
  };
  struct Target {
    int channel, quarter_us;
  };

  explicit MaestroPeer(int fd) {
    thread_.start(fd, [this](std::vector<std::uint8_t>& in) { return on_bytes(in); });
  }
  ~MaestroPeer() { thread_.stop(); }

  std::atomic<double> now_s{0.0};
  std::atomic<bool> mute{false};

  void set_end_points(int ch, int min_q, int max_q) {
    std::lock_guard l(m_);
    ch_[static_cast<std::size_t>(ch)].min_q = min_q;
    ch_[static_cast<std::size_t>(ch)].max_q = max_q;
  }
  Channel channel(int ch) const {
    std::lock_guard l(m_);
    return ch_[static_cast<std::size_t>(ch)];
  }
  std::vector<Target> targets() const {
    std::lock_guard l(m_);
    return targets_;
  }
  int outside_end_points() const { return outside_; }
  int malformed() const { return malformed_; }
  double position_q(int ch, double t) const {
    std::lock_guard l(m_);
    return ch_[static_cast<std::size_t>(ch)].motion.at(t);
  }

 private:
  std::vector<std::uint8_t> on_bytes(std::vector<std::uint8_t>& in) {
    std::vector<std::uint8_t> out;
    std::size_t i = 0;
    while (i < in.size()) {
      const std::uint8_t op = in[i];
      const std::size_t len = (op == 0x84 || op == 0x87 || op == 0x89) ? 4 : op == 0x90 ? 2 : op == 0xA1 ? 1 : 0;
      if (len == 0) {  // not a command byte: the protocol has lost sync
        ++malformed_;
        ++i;
        continue;
      }
      if (i + len > in.size()) break;  // wait for the rest
      handle(&in[i], out);
      i += len;
    }
    in.erase(in.begin(), in.begin() + static_cast<long>(i));
    return out;
  }

  void handle(const std::uint8_t* c, std::vector<std::uint8_t>& out) {
    const double t = now_s.load();
    std::lock_guard l(m_);
    if (c[0] == 0xA1) {
      if (!mute) out.insert(out.end(), {0, 0});
      return;
    }
    if (c[1] >= ch_.size() || (c[0] != 0x90 && ((c[2] | c[3]) & 0x80))) {
      ++malformed_;
      return;
    }
    Channel& ch = ch_[c[1]];
    const int value = c[0] == 0x90 ? 0 : c[2] | (c[3] << 7);  // 0x90 is two bytes long
    if (c[0] == 0x84) {
      targets_.push_back({c[1], value});
      if (value < ch.min_q || value > ch.max_q) {
        ++outside_;
        return;  // a real controller clamps; we refuse, so a test sees the mistake
      }
      const bool first = ch.target_q == 0;  // the first pulse starts where it is told
      ch.target_q = value;
      // Speed in (0.25 us)/(10 ms): quarter microseconds per second = units x 100; 0 = at once.
      ch.motion.go(t, value, ch.speed == 0 ? 1e12 : ch.speed * 100.0);
      if (first) ch.motion.from = value;
    } else if (c[0] == 0x87) {
      ch.speed = value;
    } else if (c[0] == 0x89) {
      ch.accel = value;
    } else if (c[0] == 0x90) {
      if (mute) return;
      const int q = static_cast<int>(std::lround(ch.motion.at(t)));
      out.push_back(static_cast<std::uint8_t>(q & 0xFF));
      out.push_back(static_cast<std::uint8_t>(q >> 8));
    }
  }

  mutable std::mutex m_;
  std::array<Channel, 6> ch_{};
  std::vector<Target> targets_;
  std::atomic<int> outside_{0}, malformed_{0};
  PeerThread thread_;
};

}  // namespace pan_tilt_test
