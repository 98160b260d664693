"""The realtime loop with the live view: no viewer, a Foxglove client, a stalled client.

One AFSMC loop with its recorder (one process per node, realtime, SCHED_FIFO where
allowed) runs for --duration s in four conditions, alternately, --repeat times: without
the live view; with ``live_view`` and Foxglove's own client (``test/foxglove/live.mjs``)
subscribed to every channel and decoding every message; with the view and a client that
subscribes, then never reads again; and that stalled client with the view sending every
message of the four fast topics (4000 a second).  The stalled client has a 4 KiB receive
buffer, so that what piles up for it piles up in the view (the kernel would buffer tens
of MB for a stalled Node.js socket).  Printed side by side: the loop's figures (fresh
commands, period and round-trip p99, the recorder's loss, the loop's CPU), the view's CPU
and its peak memory (the backlog a stalled client leaves is bounded), what the client
got, and for the stalled one what was still queued for it at the end and whether the
view had dropped it.
"""

import argparse
import base64
import json
import os
import pathlib
import platform
import shutil
import socket
import statistics
import struct
import subprocess
import threading
import time

from bench_realtime import recorder_loss
from graph_bench import run_graph
from hover_afsmc.graph.live import live_spec

LIVE = pathlib.Path(__file__).resolve().parents[1] / 'test' / 'foxglove' / 'live.mjs'
CONDITIONS = ('no view', 'view + client', 'view + stalled client',
              'every message + stalled client')
VIEW = '/live_view'
FAST = ('state', 'reference', 'rotor_command', 'applied_thrust')


def _free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _rss_mb(pid):
    """Resident memory of a process (MB), or 0 once it is gone."""
    try:
        with open(f'/proc/{pid}/status') as fh:
            for line in fh:
                if line.startswith('VmRSS:'):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


def _read_exact(sock, n):
    data = b''
    while len(data) < n:
        chunk = sock.recv(n - len(data))
        if not chunk:
            raise ConnectionError('closed')
        data += chunk
    return data


def _frame(sock):
    """Read one WebSocket frame of the server: (opcode, payload)."""
    head = _read_exact(sock, 2)
    n = head[1] & 0x7F
    if n == 126:
        n = struct.unpack('>H', _read_exact(sock, 2))[0]
    elif n == 127:
        n = struct.unpack('>Q', _read_exact(sock, 8))[0]
    return head[0] & 0x0F, _read_exact(sock, n)


def _send_text(sock, text):
    """Send one masked text frame (a client must mask)."""
    data, mask = text.encode(), os.urandom(4)
    n = len(data)
    head = bytes([0x81]) + (bytes([0x80 | n]) if n < 126 else
                            bytes([0x80 | 126]) + struct.pack('>H', n))
    sock.sendall(head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data)))


def stalled_client(port, stall_for, result):
    """Subscribe to every channel with a 4 KiB receive buffer, then stop reading.

    A stalled Node.js socket lets the kernel buffer tens of MB for it; this one fills the
    view's own per-client backlog within seconds.  After ``stall_for`` s (the loop still
    runs) it reads for 0.3 s: what comes at once is what was queued for it (the view's
    backlog and the kernel's buffers), and whether the view had dropped it.
    """
    end = time.monotonic() + 60
    while True:
        sock = socket.socket()
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        try:
            sock.connect(('127.0.0.1', port))
            break
        except OSError:
            sock.close()
            if time.monotonic() > end:
                return
            time.sleep(0.3)
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall((f'GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n'
                  f'Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n'
                  'Sec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: foxglove.sdk.v1\r\n'
                  '\r\n').encode())
    reply = b''
    while b'\r\n\r\n' not in reply:
        reply += sock.recv(1)
    assert b' 101 ' in reply.split(b'\r\n')[0], reply
    while True:
        opcode, payload = _frame(sock)
        if opcode == 1 and json.loads(payload).get('op') == 'advertise':
            channels = json.loads(payload)['channels']
            break
    _send_text(sock, json.dumps({'op': 'subscribe', 'subscriptions': [
        {'id': i, 'channelId': ch['id']} for i, ch in enumerate(channels)]}))
    result['subscribed'] = len(channels)
    time.sleep(stall_for)
    sock.settimeout(0.2)
    queued, closed, told, end = 0, False, False, time.monotonic() + 0.3
    while time.monotonic() < end:
        try:
            chunk = sock.recv(1 << 16)
        except socket.timeout:
            break
        except OSError:
            closed = True
            break
        if not chunk:
            closed = True
            break
        queued += len(chunk)
        told |= b'backlog on the server is full' in chunk
    sock.close()
    result.update(closed=closed or told, queued_mb=queued / 1e6)


def run_once(condition, duration, domain):
    """One run in ``condition``: the loop's figures, the view's and the client's."""
    port = _free_port()
    specs, client, stall = [], None, None
    stalled = {}
    if condition != 'no view':
        specs = [live_spec(['afsmc'], port)]
        if condition.startswith('every message'):
            # The fast topics undecimated: the most a stalled client can leave behind.
            specs[0].parameters.update({f'{t}_rate': 0.0 for t in FAST})
        if 'stalled' in condition:
            stall = threading.Thread(target=stalled_client,
                                     args=(port, max(duration - 4.0, 1.0), stalled),
                                     daemon=True)
            stall.start()
        else:
            client = subprocess.Popen(['node', str(LIVE), 'watch', str(port),
                                       str(duration + 20)], stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, text=True)
    peak = [0.0]

    def sample(graph):
        proc = graph.procs.get(VIEW)
        if proc is not None:
            peak[0] = max(peak[0], _rss_mb(proc.pid))

    try:
        res = run_graph('afsmc', 'normal', 'realtime', duration, domain, extra_specs=specs,
                        sample=sample)
    finally:
        if stall is not None:
            stall.join(30)
        watched = {}
        if client is not None:
            client.terminate()
            out, _ = client.communicate(timeout=60)
            lines = out.strip().splitlines()
            watched = json.loads(lines[-1]) if lines else {}
    st = res['stats'].get('afsmc/plant_sim') or {}
    steps = int(round(duration * 1000))
    loss = max((n for counts in res['bags'].values()
                for n in recorder_loss(counts, steps).values()), default=0)
    shutil.rmtree(res['dir'], ignore_errors=True)
    loop_cpu = sum(v for k, v in res['cpu'].items() if k != VIEW)
    return {'fresh (%)': st.get('fresh_share', 0.0) * 100,
            'period p99 (ms)': st.get('period_p99_ms', float('nan')),
            'round trip p99 (ms)': st.get('round_trip_p99_ms', float('nan')),
            'recorder loss (msgs)': loss, 'loop CPU (cores)': loop_cpu,
            'view CPU (cores)': res['cpu'].get(VIEW, 0.0), 'view peak RSS (MB)': peak[0],
            'client msgs': watched.get('messages', 0),
            'client state msgs': watched.get('topics', {}).get('/afsmc/state', 0),
            'stalled: queued at end (MB)': stalled.get('queued_mb', 0.0),
            'stalled: dropped by view': int(stalled.get('closed', False))}


def main():
    """Alternate the three conditions, print every run, then the medians side by side."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--duration', type=float, default=20.0)
    p.add_argument('--repeat', type=int, default=3)
    p.add_argument('--domain-id', type=int, default=78)
    args = p.parse_args()
    if shutil.which('node') is None or not (LIVE.parent / 'node_modules' / 'ws').is_dir():
        raise SystemExit('bench_live: needs Node.js and npm ci in test/foxglove')
    print(f'# live view beside the realtime AFSMC loop and its recorder, {args.duration:g} s, '
          f'{args.repeat} runs per condition, {platform.machine()}, {os.cpu_count()} cores, '
          f'{time.strftime("%Y-%m-%d")}')
    runs = {c: [] for c in CONDITIONS}
    for i in range(args.repeat):
        for c in CONDITIONS:
            r = run_once(c, args.duration, args.domain_id)
            runs[c].append(r)
            shown = ', '.join(f'{k} {v:.3f}' if isinstance(v, float) else f'{k} {v}'
                              for k, v in r.items())
            print(f'{i + 1} {c}: {shown}', flush=True)
    keys = list(runs[CONDITIONS[0]][0])
    width = max(len(k) for k in keys)
    print(f'\nmedian [min, max] of {args.repeat} runs')
    print(f'{"":{width}}  ' + '  '.join(f'{c:>30}' for c in CONDITIONS))
    for k in keys:
        cells = []
        for c in CONDITIONS:
            vals = [r[k] for r in runs[c]]
            cells.append(f'{statistics.median(vals):8.2f} [{min(vals):6.2f}, {max(vals):6.2f}]')
        print(f'{k:{width}}  ' + '  '.join(f'{cell:>30}' for cell in cells))


if __name__ == '__main__':
    main()
