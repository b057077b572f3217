"""A real ground station nobody here wrote, MAVProxy (``make gcs`` puts it in .venv-gcs), talks to the SITL.

MAVProxy must see a PX4 quadrotor, show its mode, position and battery, and its own ``arm throttle``,
mode change and ``disarm`` commands must take effect in the SITL. Its ``mode NAME`` command cannot set a
PX4 mode (MAVProxy 1.8.75 hands pymavlink's ``px4_map`` tuple to ``set_mode``, which sends it as a
float: "required argument is not a float"), so modes are set with its ``long MAV_CMD_DO_SET_MODE``.
"""

from __future__ import annotations

import re
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from sitl_support import free_udp_port

from tasks.vehicle import px4
from tasks.vehicle.ned import world_from_ned
from tasks.vehicle.sitl import Sitl, SitlConfig

MAVPROXY = Path(__file__).resolve().parents[2] / ".venv-gcs" / "bin" / "mavproxy.py"

pytestmark = pytest.mark.skipif(not MAVPROXY.is_file(), reason=f"{MAVPROXY} missing: `make gcs` installs MAVProxy")


class MavProxy:
    """MAVProxy as a subprocess: commands on its stdin, every line of its stdout kept."""

    def __init__(self, port: int, cwd: Path):
        self.p = subprocess.Popen([str(MAVPROXY), f"--master=udpout:127.0.0.1:{port}", "--mav20",
                                   f"--state-basedir={cwd}", "--source-system=250"], cwd=cwd,
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.lines: list[str] = []
        self.cv = threading.Condition()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.p.stdout:
            with self.cv:
                self.lines.append(line.rstrip())
                self.cv.notify_all()

    def send(self, cmd: str) -> int:
        """Send one console command; returns the index of the next output line."""
        with self.cv:
            n = len(self.lines)
        self.p.stdin.write(cmd + "\n")
        self.p.stdin.flush()
        return n

    def expect(self, pattern: str, since: int = 0, timeout: float = 15.0) -> re.Match:
        """The first output line from index ``since`` on matching ``pattern``; fails after ``timeout`` s."""
        rx = re.compile(pattern)
        end = time.monotonic() + timeout
        with self.cv:
            i = since
            while True:
                for line in self.lines[i:]:
                    i += 1
                    m = rx.search(line)
                    if m:
                        return m
                left = end - time.monotonic()
                if left <= 0:
                    pytest.fail(f"MAVProxy never printed /{pattern}/; its output:\n" + "\n".join(self.lines[-60:]))
                self.cv.wait(left)

    def close(self) -> None:
        self.p.terminate()
        try:
            self.p.wait(5)
        except subprocess.TimeoutExpired:
            self.p.kill()
            self.p.wait(5)


def _until(pred, timeout: float = 10.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.05)
    return False


@pytest.fixture(scope="module")
def task_dir(small_bench):
    out, index = small_bench
    return out / next(t for t in index["tasks"] if t["class"] == "relative")["id"]


def test_mavproxy_flies_the_sitl(task_dir, tmp_path):
    port = free_udp_port()
    sitl = Sitl(task_dir, f"udp:127.0.0.1:{port}", SitlConfig(speed_factor=2.0))
    sitl.start()
    gcs = MavProxy(port, tmp_path)
    try:
        gcs.expect(r"Detected vehicle 1:1", timeout=30)
        gcs.expect(r"Mode LOITER")  # PX4's custom mode decoded: Hold
        n = gcs.send("mode")
        assert "OFFBOARD" in gcs.expect(r"Available modes:(.*)", n).group(1)  # PX4's mode map, not ArduPilot's
        n = gcs.send("status HEARTBEAT")
        hb = gcs.expect(r"HEARTBEAT \{(.*)\}", n).group(1)
        assert "type : 2," in hb and "autopilot : 12," in hb  # MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4
        n = gcs.send("status LOCAL_POSITION_NED")
        m = gcs.expect(r"LOCAL_POSITION_NED \{.*x : ([-\d.e]+), y : ([-\d.e]+), z : ([-\d.e]+),", n)
        p_world = world_from_ned(np.array([float(v) for v in m.groups()]), sitl.cfg.local_frame)
        assert np.linalg.norm(p_world - sitl.fc.T_base0[:3, 3]) < 0.01
        for _ in range(20):  # MAVProxy knows the battery once a SYS_STATUS has come (late on a busy machine)
            n = gcs.send("bat")
            m = gcs.expect(r"Flight battery:\s+(\d+)%|No battery information", n)
            if m.group(1) is not None:
                break
            time.sleep(0.5)
        assert m.group(1) == "100"
        n = gcs.send("status SYS_STATUS")
        assert 16.0 < int(gcs.expect(r"voltage_battery : (\d+)", n).group(1)) / 1000 <= 16.8
        n = gcs.send("arm throttle")
        gcs.expect(r"^ARMED", n)
        assert _until(lambda: sitl.armed)
        main, sub = px4.mode_of_name("POSCTL")
        n = gcs.send(f"long MAV_CMD_DO_SET_MODE {px4.BASE_MODE_CUSTOM} {main} {sub}")
        gcs.expect(r"DO_SET_MODE: ACCEPTED", n)
        gcs.expect(r"Mode POSCTL", n)
        assert _until(lambda: sitl.mode == "POSCTL")
        main, sub = px4.mode_of_name("LOITER")
        n = gcs.send(f"long MAV_CMD_DO_SET_MODE {px4.BASE_MODE_CUSTOM} {main} {sub}")
        gcs.expect(r"Mode LOITER", n)
        assert _until(lambda: sitl.mode == "LOITER")
        n = gcs.send("disarm")  # still on the stand: accepted
        gcs.expect(r"^DISARMED", n)
        assert _until(lambda: not sitl.armed)
        print("\n".join(gcs.lines))
    finally:
        gcs.close()
        sitl.stop()
