"""User-space link impairment for tests/it/distributed_netns.rs when the kernel has no sch_netem.

Relay mode (run in the root namespace):

    python3 impair_relay.py relay TUN_A TUN_B [--delay-ms 20] [--loss 0.01] [--seed 10]

opens two TUN devices (IFF_TUN | IFF_NO_PI: raw IP packets), prints "ready" once they exist (the
caller then moves them into the namespaces; the file descriptors stay attached) and forwards
every packet read from one device to the other after a fixed delay, dropping a fraction of them
chosen by a seeded generator, so TCP in the namespaces sees real delay and real loss. It stops
when its stdin closes and prints "forwarded N dropped M" (N and M summed over both ways).

Probe mode (run inside a namespace):

    python3 impair_relay.py probe HOST PORT

times one TCP connect to a port nobody listens on: the refusal (RST) comes back after one round
trip, so the printed "rtt_ms X" is an independent measurement of the delay on the path.
"""

import argparse
import collections
import fcntl
import os
import random
import select
import socket
import struct
import sys
import time

TUNSETIFF = 0x400454CA
IFF_TUN = 0x0001
IFF_NO_PI = 0x1000
MAX_PACKET = 65536


def open_tun(name):
    fd = os.open("/dev/net/tun", os.O_RDWR | os.O_NONBLOCK)
    fcntl.ioctl(fd, TUNSETIFF, struct.pack("16sH", name.encode(), IFF_TUN | IFF_NO_PI))
    return fd


def relay(args):
    fd_a, fd_b = open_tun(args.tun_a), open_tun(args.tun_b)
    peer = {fd_a: fd_b, fd_b: fd_a}
    rng = random.Random(args.seed)
    delay = args.delay_ms / 1000.0
    pending = collections.deque()  # (due, out_fd, packet): FIFO, since the delay is constant
    forwarded = dropped = unwritable = 0
    print("ready", flush=True)
    stdin = sys.stdin.fileno()
    watched = [fd_a, fd_b, stdin]
    while True:
        now = time.monotonic()
        while pending and pending[0][0] <= now:
            _, out, packet = pending.popleft()
            try:
                os.write(out, packet)
                forwarded += 1
            except OSError:
                # The device is not up yet on its side: the packet is lost like on a dead link.
                unwritable += 1
        timeout = max(0.0, pending[0][0] - now) if pending else None
        readable, _, _ = select.select(watched, [], [], timeout)
        if stdin in readable and not os.read(stdin, 4096):
            break
        arrived = time.monotonic()
        for fd in readable:
            if fd == stdin:
                continue
            while True:
                try:
                    packet = os.read(fd, MAX_PACKET)
                except BlockingIOError:
                    break
                if rng.random() < args.loss:
                    dropped += 1
                else:
                    pending.append((arrived + delay, peer[fd], packet))
    print(f"forwarded {forwarded} dropped {dropped} unwritable {unwritable}", flush=True)


def probe(args):
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.settimeout(10)
        started = time.monotonic()
        try:
            sock.connect((args.host, args.port))
        except ConnectionRefusedError:
            pass
        else:
            sys.exit(f"probe: something listens on {args.host}:{args.port}")
        print(f"rtt_ms {(time.monotonic() - started) * 1000:.1f}", flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    modes = parser.add_subparsers(dest="mode", required=True)
    r = modes.add_parser("relay")
    r.add_argument("tun_a")
    r.add_argument("tun_b")
    r.add_argument("--delay-ms", type=float, default=20.0)
    r.add_argument("--loss", type=float, default=0.01)
    r.add_argument("--seed", type=int, default=10)
    p = modes.add_parser("probe")
    p.add_argument("host")
    p.add_argument("port", type=int)
    args = parser.parse_args()
    relay(args) if args.mode == "relay" else probe(args)


if __name__ == "__main__":
    main()
