#include "plc_io/serial_port.hpp"

#include <fcntl.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace plc_io {
namespace {

// Deadlines on the wall clock: a serial line is real I/O, whatever clock the cell runs on.
TimeNs monotonic_ns() {
  static const SteadyClock clock;
  return clock.now();
}

// Waits for `events` on fd until the deadline: >0 ready, 0 timed out, <0 error.
int wait_for(int fd, short events, TimeNs deadline) {
  for (;;) {
    const TimeNs left = deadline - monotonic_ns();
    if (left <= 0) return 0;
    pollfd p{fd, events, 0};
    const int ms = static_cast<int>((left + 999'999) / 1'000'000);
    const int r = ::poll(&p, 1, ms);
    if (r < 0 && errno == EINTR) continue;
    if (r > 0 && (p.revents & (POLLERR | POLLNVAL | POLLHUP))) return -1;
    if (r != 0) return r;
  }
}

}  // namespace

std::optional<unsigned> termios_speed(int baud) {
  switch (baud) {
    case 1200: return B1200;
    case 2400: return B2400;
    case 4800: return B4800;
    case 9600: return B9600;
    case 19200: return B19200;
    case 38400: return B38400;
    case 57600: return B57600;
    case 115200: return B115200;
    case 230400: return B230400;
    default: return std::nullopt;
  }
}

IoStatus SerialPort::open(const std::string& device, int baud) {
  close();
  const auto speed = termios_speed(baud);
  if (!speed) return IoStatus::fail(IoCode::config, device + ": baud rate " + std::to_string(baud) + " is not a termios rate");
  const int fd = ::open(device.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) return IoStatus::fail(IoCode::unavailable, device + ": " + std::strerror(errno));
  termios t{};
  if (::tcgetattr(fd, &t) != 0) {
    const std::string why = std::strerror(errno);
    ::close(fd);
    return IoStatus::fail(IoCode::config, device + ": not a serial port (" + why + ")");
  }
  ::cfmakeraw(&t);  // 8 data bits, no parity, no echo, no translation
  t.c_cflag |= CLOCAL | CREAD;
  t.c_cflag &= ~static_cast<tcflag_t>(CSTOPB | CRTSCTS);
  t.c_iflag &= ~static_cast<tcflag_t>(IXON | IXOFF | IXANY);
  t.c_cc[VMIN] = 0;
  t.c_cc[VTIME] = 0;
  ::cfsetispeed(&t, *speed);
  ::cfsetospeed(&t, *speed);
  if (::tcsetattr(fd, TCSANOW, &t) != 0) {
    const std::string why = std::strerror(errno);
    ::close(fd);
    return IoStatus::fail(IoCode::config, device + ": cannot set 8N1 raw (" + why + ")");
  }
  ::tcflush(fd, TCIOFLUSH);
  fd_ = fd;
  device_ = device;
  return IoStatus::success();
}

void SerialPort::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

IoStatus SerialPort::write_all(const std::uint8_t* data, std::size_t n, TimeNs timeout) {
  if (fd_ < 0) return IoStatus::fail(IoCode::not_open, device_ + ": write before open");
  const TimeNs deadline = monotonic_ns() + timeout;
  std::size_t done = 0;
  while (done < n) {
    const ssize_t w = ::write(fd_, data + done, n - done);
    if (w > 0) {
      done += static_cast<std::size_t>(w);
      continue;
    }
    if (w < 0 && errno != EAGAIN && errno != EINTR)
      return IoStatus::fail(IoCode::hardware, device_ + ": write: " + std::strerror(errno));
    const int r = wait_for(fd_, POLLOUT, deadline);
    if (r == 0) return IoStatus::fail(IoCode::timeout, device_ + ": write timed out");
    if (r < 0) return IoStatus::fail(IoCode::hardware, device_ + ": write: port error");
  }
  return IoStatus::success();
}

IoStatus SerialPort::read_exact(std::uint8_t* out, std::size_t n, TimeNs timeout, std::size_t* got) {
  if (got) *got = 0;
  if (fd_ < 0) return IoStatus::fail(IoCode::not_open, device_ + ": read before open");
  const TimeNs deadline = monotonic_ns() + timeout;
  std::size_t done = 0;
  while (done < n) {
    const ssize_t r = ::read(fd_, out + done, n - done);
    if (r > 0) {
      done += static_cast<std::size_t>(r);
      if (got) *got = done;
      continue;
    }
    if (r < 0 && errno != EAGAIN && errno != EINTR && errno != EIO)
      return IoStatus::fail(IoCode::hardware, device_ + ": read: " + std::strerror(errno));
    const int w = wait_for(fd_, POLLIN, deadline);
    if (w == 0)
      return IoStatus::fail(IoCode::timeout, device_ + ": no reply within " +
                                                 std::to_string(timeout / 1'000'000) + " ms (" +
                                                 std::to_string(done) + " of " + std::to_string(n) + " bytes)");
    if (w < 0) return IoStatus::fail(IoCode::hardware, device_ + ": read: port error");
  }
  return IoStatus::success();
}

void SerialPort::drop_input() {
  if (fd_ >= 0) ::tcflush(fd_, TCIFLUSH);
}

}  // namespace plc_io
