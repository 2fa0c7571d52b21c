#!/usr/bin/env python3
"""Attackers on a running view, until killed: 8 clients sending a request head a byte every
200 ms, 16 event streams that never read, a flood of 4000 header lines and a body over the
limit every 100 ms, and 8 connections opened and left idle every second. For scripts/bench-view
(the loop's frames a second with the view attacked, beside the same without).

    attack.py http://IP:PORT
"""
import socket
import sys
import threading
import time

host, port = sys.argv[1].removeprefix("http://").rstrip("/").split(":")
addr = (host, int(port))


def connect():
    s = socket.create_connection(addr, timeout=30)
    s.settimeout(30)
    return s


def slow():
    while True:
        try:
            s = connect()
            for b in b"GET /state.json HTTP/1.1\r\nX-Slow: " + b"a" * 1000:
                s.send(bytes([b]))
                time.sleep(0.2)
        except OSError:
            time.sleep(0.2)


def never_reading():
    while True:
        try:
            s = connect()
            s.send(b"GET /events HTTP/1.1\r\nHost: x\r\n\r\n")
            while s.recv(1, socket.MSG_PEEK):
                time.sleep(1)
        except OSError:
            time.sleep(0.2)


def floods():
    many = b"GET / HTTP/1.1\r\n" + b"".join(b"X-Flood-%d: yes\r\n" % i for i in range(4000))
    body = b"POST /command HTTP/1.1\r\nHost: x\r\nContent-Length: 99999\r\n\r\n"
    while True:
        for req in (many, body):
            try:
                s = connect()
                s.sendall(req)
                s.recv(4096)
                s.close()
            except OSError:
                pass
        time.sleep(0.1)


def idle():
    held = []
    while True:
        try:
            held.append(connect())
        except OSError:
            pass
        held = held[-8:]
        time.sleep(0.125)


for f, n in ((slow, 8), (never_reading, 16), (floods, 1), (idle, 1)):
    for _ in range(n):
        threading.Thread(target=f, daemon=True).start()
while True:
    time.sleep(1)
