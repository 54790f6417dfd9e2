"""Probe a running Attune (docs/security.md): RSS under 100 MB POSTs; sign-in timing; a
sign-in flood's cost to other requests."""

import socket
import statistics
import sys
import threading
import time

import httpx

base, pid = sys.argv[1], int(sys.argv[2])


def rss_mib():
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS"):
                return int(line.split()[1]) / 1024


def post_100mb():
    host, port = base.split("//")[1].split(":")
    s = socket.create_connection((host, int(port)))
    s.sendall(
        b"POST /api/patients HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
        b"Transfer-Encoding: chunked\r\n\r\n"
    )
    chunk = b"x" * 65536
    try:
        for _ in range(1600):  # 100 MiB
            s.sendall(b"%x\r\n" % len(chunk) + chunk + b"\r\n")
        s.sendall(b"0\r\n\r\n")
    except OSError:
        pass
    try:
        s.settimeout(10)
        print("  answer:", s.recv(200).split(b"\r\n")[0].decode())
    except OSError as e:
        print("  answer: connection closed", e)
    s.close()


before = rss_mib()
threads = [threading.Thread(target=post_100mb) for _ in range(3)]
for t in threads:
    t.start()
peak = before
while any(t.is_alive() for t in threads):
    peak = max(peak, rss_mib())
    time.sleep(0.05)
print(f"RSS before {before:.0f} MiB, peak during 3x100 MB POSTs {peak:.0f} MiB")


def timed(user):
    t = time.perf_counter()
    r = httpx.post(base + "/api/auth/token", data={"username": user, "password": "wrong-password"})
    return time.perf_counter() - t, r.status_code


known, unknown = [], []
for i in range(4):  # within the per-account limit of 5
    known.append(timed("alice")[0])
    unknown.append(timed(f"nobody{i}")[0])
k, u = statistics.median(known), statistics.median(unknown)
print(
    f"sign-in median: known user {k * 1000:.1f} ms, unknown user {u * 1000:.1f} ms, "
    f"ratio {k / u:.2f}"
)
codes = [timed("alice")[1] for _ in range(3)]
print("further wrong passwords for alice:", codes)


def latencies(seconds: float) -> list[float]:
    """Times of a cheap request (the server's clock) sent one after another for ``seconds``."""
    found, end = [], time.perf_counter() + seconds
    with httpx.Client(base_url=base) as client:
        while time.perf_counter() < end:
            t = time.perf_counter()
            client.get("/api/time")
            found.append(time.perf_counter() - t)
    return found


def flood(stop: threading.Event, answers: list[int]) -> None:
    with httpx.Client(base_url=base) as client:
        n = 0
        while not stop.is_set():
            n += 1
            user = f"flood{threading.get_ident() % 1000}x{n}"
            form = {"username": user, "password": "wrong-password"}
            answers.append(client.post("/api/auth/token", data=form).status_code)


quiet = latencies(3)
stop, answers = threading.Event(), []
flooders = [threading.Thread(target=flood, args=(stop, answers)) for _ in range(4)]
for t in flooders:
    t.start()
flooded = latencies(5)
stop.set()
for t in flooders:
    t.join()
print(
    f"GET /api/time median: quiet {statistics.median(quiet) * 1000:.1f} ms, during a 4-thread "
    f"sign-in flood {statistics.median(flooded) * 1000:.1f} ms "
    f"(p95 {sorted(flooded)[int(len(flooded) * 0.95)] * 1000:.1f} ms); flood answers: "
    + ", ".join(f"{answers.count(c)} x {c}" for c in sorted(set(answers)))
)
