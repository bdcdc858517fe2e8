#!/usr/bin/python3
"""The .deb on a fresh Debian 12: installed with apt, booted under a real systemd, the service up.

Opt-in (CELL_FRESH_ROOT=1): it takes minutes, needs root, systemd-nspawn (systemd-container) and
network to Debian's mirror. Without the option it says so and exits 77 (ctest's skip code).

What it does, as a customer's machine would:
  1. builds the package with cpack from the build tree (into a folder of its own);
  2. unpacks a fresh Debian 12 minbase root (the tarball $CELL_FRESH_BASE, default
     /tmp/fresh-base.tar; made with debootstrap if absent) and checks it holds no cell;
  3. in a chroot: apt installs systemd-sysv (what makes the root a bootable Debian 12 machine) and
     downloads, without installing, the package's dependencies from Debian;
  4. boots the root with `systemd-nspawn -b --private-network` (systemd as PID 1, only loopback);
  5. inside the booted system, `apt-get install ./cell.deb` from apt's cache: dpkg runs the
     postinst under a running systemd, which makes the user and enables and starts the service;
     a dependency the package does not declare is missing there, and the cell then cannot start;
  6. checks the package's file list on disk, the user `cell`, /etc/cell/line.yaml as a conffile,
     `systemctl is-active cell` (Type=notify: active only after the cell's READY=1), the main
     process running as `cell`, no restart, and the PLC port answering on the container's
     loopback with the map's fixed test values and a heartbeat that moves, the HMI answering;
  7. systemd's own watchdog: with a drop-in that makes the loop hang (`cell run --hang-after-s`),
     systemd logs a watchdog timeout and restarts the cell.
Every mount, the container and the root are removed on every way out.
Usage: test_fresh_root.py BUILD_DIR"""
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time

SKIP = 77
OPTION = "CELL_FRESH_ROOT"
DEB_ENV = {"PATH": "/usr/sbin:/usr/bin:/sbin:/bin", "DEBIAN_FRONTEND": "noninteractive",
           "LC_ALL": "C.UTF-8", "HOME": "/root"}


class Failure(Exception):
    pass


def log(msg):
    print(f"[{time.monotonic() - T0:6.1f} s] {msg}", flush=True)


def run(cmd, what, timeout_s=900, env=None, check=True):
    """Runs cmd, returns its stdout; a failure names what was being done and shows the output."""
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                       timeout=timeout_s, env=env)
    if check and p.returncode != 0:
        raise Failure(f"{what}: exit {p.returncode} from {' '.join(cmd)}\n{p.stdout[-4000:]}")
    return p.stdout


def mounts_under(root):
    with open("/proc/self/mounts") as f:
        points = [line.split()[1].replace("\\040", " ") for line in f]
    return sorted((m for m in points if m == root or m.startswith(root + "/")), key=len, reverse=True)


def unmount_all(root):
    for m in mounts_under(root):
        subprocess.run(["umount", "-l", m], stderr=subprocess.DEVNULL)


def mirror():
    """The first URIs of the host's deb822 sources, as debootstrap's mirror (else its default)."""
    try:
        with open("/etc/apt/sources.list.d/debian.sources") as f:
            m = re.search(r"^URIs:\s*(\S+)", f.read(), re.M)
            return [m.group(1)] if m else []
    except OSError:
        return []


def base_tarball(work):
    tar = os.environ.get("CELL_FRESH_BASE", "/tmp/fresh-base.tar")
    if os.path.isfile(tar):
        log(f"fresh Debian 12 minbase root from {tar}")
        return tar
    log(f"{tar} absent: debootstrap --variant=minbase bookworm (minutes)")
    if not shutil.which("debootstrap"):
        raise Failure("debootstrap is missing (scripts/setup.sh installs it)")
    made = os.path.join(work, "debootstrap")
    run(["debootstrap", "--variant=minbase", "bookworm", made] + mirror(), "debootstrap", timeout_s=1800)
    partial = tar + f".partial-{os.getpid()}"
    run(["tar", "-C", made, "-cf", partial, "."], "packing the debootstrapped root")
    os.replace(partial, tar)  # kept for the next run; a fresh root is unpacked from it every time
    shutil.rmtree(made)
    return tar


def build_deb(build_dir, work):
    out = os.path.join(work, "package")
    run(["cpack", "-G", "DEB", "--config", os.path.join(build_dir, "CPackConfig.cmake"), "-B", out],
        "cpack -G DEB", timeout_s=300)
    debs = [f for f in os.listdir(out) if f.endswith(".deb")]
    if len(debs) != 1:
        raise Failure(f"cpack made {debs} in {out}, expected one .deb")
    deb = os.path.join(out, debs[0])
    log(f"package {debs[0]}: {os.path.getsize(deb)} bytes")
    return deb


def package_files(deb):
    """The regular files and symlinks the .deb holds, as absolute paths."""
    files = []
    for line in run(["dpkg-deb", "-c", deb], "listing the package").splitlines():
        kind, path = line[0], line.split()[5]
        if kind != "d":
            files.append(path[1:] if path.startswith(".") else path)
    return files


def unpack_root(tar, root):
    os.makedirs(root)
    run(["tar", "-C", root, "-xf", tar], "unpacking the fresh root")
    with open(os.path.join(root, "etc/debian_version")) as f:
        version = f.read().strip()
    if not version.startswith("12"):
        raise Failure(f"the base root is Debian {version}, not 12")
    if os.path.exists(os.path.join(root, "usr/bin/cell")) or os.path.exists(os.path.join(root, "etc/cell")):
        raise Failure("the base root already holds the cell: it is not fresh")
    with open(os.path.join(root, "etc/passwd")) as f:
        if re.search(r"^cell:", f.read(), re.M):
            raise Failure("the base root already has a user cell: it is not fresh")
    # The apt sources of a Debian 12 machine: the host's (bookworm, -updates, -security), else the base's.
    if os.path.isfile("/etc/apt/sources.list.d/debian.sources"):
        shutil.copy("/etc/apt/sources.list.d/debian.sources", os.path.join(root, "etc/apt/sources.list.d/"))
        if os.path.exists(os.path.join(root, "etc/apt/sources.list")):
            os.remove(os.path.join(root, "etc/apt/sources.list"))
    shutil.copy("/etc/resolv.conf", os.path.join(root, "etc/resolv.conf"))


def prepare_in_chroot(root, deb_in_root):
    """With the network: systemd as init, and the package's dependencies downloaded from Debian."""
    for src, dst, args in (("proc", "proc", ["-t", "proc"]), ("sys", "sys", ["-t", "sysfs"]),
                           ("/dev", "dev", ["--rbind"])):
        run(["mount"] + args + [src, os.path.join(root, dst)], f"mounting {dst} in the root")
    try:
        chroot = ["chroot", root]
        run(chroot + ["apt-get", "update", "-q"], "apt-get update in the root", env=DEB_ENV)
        run(chroot + ["apt-get", "install", "-y", "-q", "--no-install-recommends", "systemd-sysv"],
            "installing systemd-sysv in the root", env=DEB_ENV)
        # apt cannot --download-only a local .deb: what installing it would bring, by name, instead.
        plan = run(chroot + ["apt-get", "install", "-s", "-q", "--no-install-recommends", deb_in_root],
                   "apt's plan to install the package", env=DEB_ENV)
        deps = [name for name in re.findall(r"^Inst (\S+) ", plan, re.M) if name != "cell"]
        if deps:
            run(chroot + ["apt-get", "install", "-y", "-q", "--no-install-recommends", "--download-only"] + deps,
                "downloading the package's dependencies", env=DEB_ENV)
        log(f"{len(deps)} dependencies downloaded from Debian")
    finally:
        unmount_all(root)


class Container:
    """The root booted by systemd-nspawn: systemd as PID 1, a network namespace with loopback only."""

    def __init__(self, root, name):
        self.root, self.name = root, name
        # --keep-unit --register=no: the host's PID 1 is not systemd, so no scope or machined here.
        self.proc = subprocess.Popen(
            ["systemd-nspawn", "-D", root, "-M", name, "--keep-unit", "--register=no", "--private-network",
             "-b", "--console=pipe"],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, text=True,
            start_new_session=True)
        self.leader = None

    def wait_booted(self, within_s):
        end = time.monotonic() + within_s
        while time.monotonic() < end:
            if self.proc.poll() is not None:
                raise Failure(f"systemd-nspawn exited {self.proc.returncode}:\n{self.proc.stdout.read()[-4000:]}")
            if self.leader is None:
                kids = subprocess.run(["pgrep", "-P", str(self.proc.pid)], stdout=subprocess.PIPE, text=True).stdout.split()
                self.leader = int(kids[0]) if kids else None
            if self.leader is not None:
                state = self.sh(["systemctl", "is-system-running"], check=False).strip()
                if state in ("running", "degraded"):
                    return state
            time.sleep(0.5)
        raise Failure(f"the container's systemd did not finish booting within {within_s} s")

    def sh(self, cmd, what=None, check=True, timeout_s=600, netns_only=False):
        """Runs cmd in the container's namespaces (all of them, or only its network with the host's tools)."""
        ns = ["-n"] if netns_only else ["-a"]
        return run(["nsenter", "-t", str(self.leader)] + ns + cmd, what or " ".join(cmd), timeout_s=timeout_s,
                   env=DEB_ENV, check=check)

    def stop(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)  # nspawn asks the container's systemd to halt
            try:
                self.proc.wait(timeout=60)
                log(f"container halted: systemd-nspawn exit {self.proc.returncode}")
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
                log("container did not halt within 60 s: killed")
        # nspawn leaves its propagation folder behind when /run is not a tmpfs.
        shutil.rmtree(f"/run/systemd/nspawn/propagate/{self.name}", ignore_errors=True)


def check_install(c, deb_files, deb_in_root):
    # Everything it needs is in apt's cache (no network in here); apt's --no-download refuses local .debs.
    out = c.sh(["apt-get", "install", "-y", "-q", "--no-install-recommends", deb_in_root],
               "apt-get install of the package in the booted root")
    log("installed with apt in the booted root")
    for line in out.splitlines():
        if re.search(r"^(Setting up|Unpacking) cell ", line):
            print("  " + line)
    status = c.sh(["dpkg-query", "-W", "-f=${Status} ${Version}", "cell"])
    if not status.startswith("install ok installed"):
        raise Failure(f"dpkg says the cell is {status!r}")
    listed = set(c.sh(["dpkg-query", "-L", "cell"]).split())
    for path in deb_files:
        if path not in listed:
            raise Failure(f"{path} is in the package but not in dpkg's file list")
        if not os.path.lexists(c.root + path):
            raise Failure(f"{path} is in the package but not on the disk")
    for needed in ("/usr/bin/cell", "/usr/lib/systemd/system/cell.service", "/etc/cell/line.yaml",
                   "/usr/share/doc/cell/install.md"):
        if needed not in deb_files:
            raise Failure(f"the package lacks {needed}")
    if not any(p.startswith("/usr/share/cell/recipes/") for p in deb_files):
        raise Failure("the package holds no recipe under /usr/share/cell/recipes")
    log(f"{len(deb_files)} files of the package on disk and in dpkg's list: " + " ".join(deb_files))
    missing = [line for line in c.sh(["ldd", "/usr/bin/cell"]).splitlines() if "not found" in line]
    if missing:
        raise Failure("libraries the package does not depend on: " + "; ".join(missing))
    conffiles = c.sh(["dpkg-query", "-W", "-f=${Conffiles}", "cell"]).split()
    if "/etc/cell/line.yaml" not in conffiles:
        raise Failure(f"/etc/cell/line.yaml is not a conffile (conffiles: {conffiles})")
    md5 = conffiles[conffiles.index("/etc/cell/line.yaml") + 1]
    if c.sh(["md5sum", "/etc/cell/line.yaml"]).split()[0] != md5:
        raise Failure("/etc/cell/line.yaml differs from the conffile dpkg recorded")
    log("/etc/cell/line.yaml is a conffile, as shipped")


def check_user(c):
    user = c.sh(["getent", "passwd", "cell"], "the user cell", check=False).strip()
    if not user:
        raise Failure("the postinst made no user cell")
    _, _, uid, gid, _, home, shell = user.split(":")
    if int(uid) >= 1000:
        raise Failure(f"cell is not a system user: uid {uid}")
    if home != "/var/lib/cell" or not shell.endswith("nologin"):
        raise Failure(f"cell's home and shell: {home} {shell}")
    group = c.sh(["getent", "group", "cell"]).strip().split(":")
    if group[2] != gid:
        raise Failure(f"cell's primary group is {gid}, not the group cell ({group})")
    owner = c.sh(["stat", "-c", "%U:%G %a", "/var/lib/cell"]).strip()
    if owner != "cell:cell 750":
        raise Failure(f"/var/lib/cell is {owner}, expected cell:cell 750")
    log(f"user {user}; groups: {c.sh(['id', '-nG', 'cell']).strip()}; /var/lib/cell {owner}")


def service_props(c):
    props = "ActiveState,SubState,Type,NRestarts,MainPID,WatchdogUSec,UnitFileState,User"
    out = c.sh(["systemctl", "show", "cell", "-p", props])
    return dict(line.split("=", 1) for line in out.splitlines() if "=" in line)


def check_service(c):
    # The postinst's `systemctl restart` waited for READY=1 (Type=notify); so is-active says READY came.
    active = c.sh(["systemctl", "is-active", "cell"], check=False).strip()
    p = service_props(c)
    if active != "active" or p.get("Type") != "notify":
        journal = c.sh(["journalctl", "-u", "cell", "--no-pager", "-n", "40"], check=False)
        raise Failure(f"cell.service is {active!r} ({p}):\n{journal}")
    if p["UnitFileState"] != "enabled":
        raise Failure(f"cell.service is {p['UnitFileState']}, not enabled: it would not start at boot")
    user = c.sh(["stat", "-c", "%U", "/proc/" + p["MainPID"]], check=False).strip()  # minbase has no ps
    if user != "cell":
        raise Failure(f"the cell's main process {p['MainPID']} runs as {user!r}, not cell")
    log(f"systemctl is-active cell: {active} ({p['SubState']}, Type=notify so READY=1 came, "
        f"WatchdogUSec={p['WatchdogUSec']}, main pid {p['MainPID']} as {user})")
    return p


def read_plc(c):
    """Input registers 0..11 from the PLC port on the container's loopback (the host's mbpoll in its netns)."""
    out = c.sh(["mbpoll", "-m", "tcp", "-p", "1502", "-a", "1", "-t", "3", "-0", "-r", "0", "-c", "12", "-1",
                "-o", "2", "127.0.0.1"], "reading the PLC port", check=False, netns_only=True, timeout_s=30)
    regs = {int(a): int(v) for a, v in re.findall(r"^\[(\d+)\]:\s+(-?\d+)", out, re.M)}
    if len(regs) != 12:
        raise Failure(f"the PLC port did not answer on the container's loopback:\n{out}")
    return regs


def check_plc(c):
    first = read_plc(c)
    if first[0] != 3 or first[1] != 0x1234:
        raise Failure(f"PLC map_version {first[0]}, test_u16 {first[1]}: not the cell's map")
    end = time.monotonic() + 20
    while time.monotonic() < end:
        time.sleep(1)
        later = read_plc(c)
        if later[10] != first[10]:
            log(f"PLC port 1502 on loopback: map version {later[0]}, test_u16 0x{later[1]:04X}, "
                f"status 0x{later[6]:04X}, heartbeat {first[10]} -> {later[10]} (the frame loop runs)")
            return
    raise Failure(f"the PLC heartbeat stayed at {first[10]} for 20 s: the frame loop does not run")


def hmi_status(c):
    """The HTTP status of the HMI's /api/status on the container's loopback (the host's python in its netns)."""
    probe = ("import urllib.request\ntry:\n  print(urllib.request.urlopen('http://127.0.0.1:8080/api/status', "
             "timeout=5).status)\nexcept Exception as e:\n  print(repr(e))")
    return c.sh(["/usr/bin/python3", "-c", probe], "asking the HMI", check=False, netns_only=True, timeout_s=30).strip()


def check_watchdog(c):
    """systemd's own watchdog: a drop-in makes the loop hang 5 s after the start (`--hang-after-s`);
    WatchdogSec=10s later systemd must kill the cell and start it again (Restart=on-failure)."""
    dropin = os.path.join(c.root, "etc/systemd/system/cell.service.d")
    os.makedirs(dropin)
    with open(os.path.join(dropin, "hang.conf"), "w") as f:
        f.write("[Service]\nExecStart=\nExecStart=/usr/bin/cell run --line /etc/cell/line.yaml --hang-after-s 5\n")
    c.sh(["systemctl", "daemon-reload"])
    c.sh(["systemctl", "restart", "cell"], "restarting the cell with a loop that hangs")
    before = service_props(c)
    end = time.monotonic() + 60
    while time.monotonic() < end:
        time.sleep(1)
        now = service_props(c)
        if int(now["NRestarts"]) > int(before["NRestarts"]) and now["ActiveState"] == "active":
            break
    else:
        raise Failure(f"systemd did not restart the hung cell within 60 s: {before} then {now}")
    journal = c.sh(["journalctl", "-u", "cell", "--no-pager", "-o", "cat"])
    if not re.search(r"cell\.service: Watchdog timeout", journal):
        raise Failure("the cell was restarted, but not by the watchdog:\n" + journal[-3000:])
    log(f"the watchdog: loop hung, systemd logged a watchdog timeout and restarted the cell "
        f"(main pid {before['MainPID']} -> {now['MainPID']}, NRestarts {now['NRestarts']})")
    shutil.rmtree(dropin)
    c.sh(["systemctl", "daemon-reload"])
    c.sh(["systemctl", "restart", "cell"], "restarting the cell as shipped")


def main():
    if os.environ.get(OPTION) != "1":
        print(f"SKIPPED: test_fresh_root was not asked for: set {OPTION}=1 to run it (minutes; root, "
              "systemd-nspawn and network to Debian's mirror). Nothing was checked.", flush=True)
        return SKIP
    build_dir = os.path.abspath(sys.argv[1])
    if os.geteuid() != 0:
        raise Failure(f"{OPTION}=1 needs root (chroot, mounts, systemd-nspawn)")
    for tool in ("systemd-nspawn", "nsenter", "mbpoll", "cpack", "dpkg-deb"):
        if not shutil.which(tool):
            raise Failure(f"{tool} is missing (scripts/setup.sh installs it)")
    work = tempfile.mkdtemp(prefix="cell-fresh-root-", dir="/var/tmp")
    root = os.path.join(work, "root")
    container = None
    try:
        deb = build_deb(build_dir, work)
        deb_files = package_files(deb)
        unpack_root(base_tarball(work), root)
        deb_in_root = "/root/" + os.path.basename(deb)
        shutil.copy(deb, root + deb_in_root)
        log("fresh root unpacked: Debian 12, no cell, no user cell")
        prepare_in_chroot(root, deb_in_root)
        log("chroot: systemd-sysv installed, the package's dependencies downloaded from Debian")
        container = Container(root, f"cell-fresh-{os.getpid()}")
        log(f"booted with systemd-nspawn: {container.wait_booted(120)}")
        check_install(container, deb_files, deb_in_root)
        check_user(container)
        started = check_service(container)
        check_plc(container)
        again = service_props(container)
        if again["NRestarts"] != "0" or again["MainPID"] != started["MainPID"] or again["ActiveState"] != "active":
            raise Failure(f"the service did not stay up: {started} then {again}")
        log(f"still active, main pid {again['MainPID']}, NRestarts 0")
        status = hmi_status(container)
        if status != "200":
            raise Failure(f"the HMI's /api/status on the container's loopback port 8080: {status}")
        log("HMI port 8080 on loopback: /api/status 200")
        check_watchdog(container)
        print("PASS: the .deb installs on a fresh Debian 12 with apt and the service comes up under systemd",
              flush=True)
        return 0
    except (Failure, subprocess.TimeoutExpired) as e:
        print(f"FAIL: {e}", flush=True)
        return 1
    finally:
        if container is not None:
            container.stop()
        unmount_all(root)
        if mounts_under(root):
            print(f"FAIL: mounts left under {root}: {mounts_under(root)}", flush=True)
            return 1  # never delete through a mount
        shutil.rmtree(work, ignore_errors=True)
        log("cleaned up: container stopped, no mounts, root removed")


def interrupted(signum, _frame):
    raise Failure(f"interrupted by signal {signum}")  # so the container, mounts and root are removed


T0 = time.monotonic()
if __name__ == "__main__":
    signal.signal(signal.SIGTERM, interrupted)
    signal.signal(signal.SIGINT, interrupted)
    try:
        sys.exit(main())
    except Failure as e:
        print(f"FAIL: {e}", flush=True)
        sys.exit(1)
