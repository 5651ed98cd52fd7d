"""The view's server: one :class:`Session` (a world, a policy, the controls) per browser
tab, a websocket that streams binary frames, and :func:`serve` to run it on loopback.

Frame format (one binary websocket message, little-endian):

======================  ============================================================
``u32`` n               length of the JSON header that follows
header (n bytes)        tick, world size, counts, metrics, wind, field maxima (padded
                        with spaces to a multiple of 4 bytes)
``u8[h*w]`` de          log(1 + phi_de) scaled to 0..255 by its current maximum
``u8[h*w]`` hz          log(1 + phi_hz), likewise
``u8[h*w]`` flags       1 blocked, 2 wall, 4 station, 8 placed beacon on, 16 off
(padding to 4 bytes)
``f32[C*5]`` carriers   x, y, heading (degrees), failed (0/1), charge (share)
``f32[D*4]`` demands    pxcor, pycor, remaining work (share of required), beacon (0/1)
======================  ============================================================

Rows of the grids are south to north (row 0 = min_pycor), as everywhere in xsycon.
"""

from __future__ import annotations

import asyncio
import errno
import json
import math
import os
import socket
import struct
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from xsycon_env import _core
from xsycon_env.config import resolve_config

#: A policy for the picker: called with the world's config and a seed, it returns an
#: object mapping a (C, obs) float32 batch to (C,) int actions; an ``observation``
#: attribute, if it has one, is the observation table the policy needs (a trained
#: model's). ``None`` is the built-in greedy controller, run in Rust.
PolicyFactory = Callable[[_core.Config, int], Any] | None

#: The sliders of the page: config key -> (min, max, step).
SLIDERS: dict[str, tuple[float, float, float]] = {
    "num_carriers": (1, 200, 1),
    "p_new_de": (0.0, 0.2, 0.005),
    "hazard": (0.0, 0.4, 0.01),
    "kappa": (0.0, 3.0, 0.05),
    "beacon_bonus": (0.0, 10.0, 0.5),
    "diff_de": (0.0, 0.6, 0.01),
    "decay_de": (0.0, 0.1, 0.002),
}
#: Ticks per frame the speed control allows.
MAX_TICKS_PER_FRAME = 2000
#: Frames per second the server sends at most while running.
MAX_FPS = 60
#: Seconds of simulation a frame may take at most: a large world's ticks (a 1025 x 1025
#: world runs some 100 a second) stop short of the speed asked for instead of leaving
#: the page without an answer for seconds.
FRAME_BUDGET = 0.25
STATIC = Path(__file__).resolve().parent / "static"


def page_number(where: str, v: Any, whole: bool = False) -> int | float:
    """A number in a message from the page: finite, and a whole number that fits an i32
    if ``whole``; otherwise a TypeError or ValueError naming ``where`` for the page."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise TypeError(f"{where}: expected a number, got {v!r}")
    if not math.isfinite(v):
        raise ValueError(f"{where}: expected a finite number, got {v!r}")
    if whole:
        if v != int(v) or not -(2**31) <= v < 2**31:
            raise ValueError(f"{where}: expected a whole number, got {v!r}")
        return int(v)
    return float(v)


def page_message(text: str) -> dict[str, Any]:
    """A message from the page: a JSON object with a ``cmd``, or a ValueError."""
    try:
        msg = json.loads(text)
    except json.JSONDecodeError:
        msg = None
    if not isinstance(msg, dict) or not isinstance(msg.get("cmd"), str):
        raise ValueError(f'message: expected a JSON object with a "cmd", got {text[:80]!r}')
    return msg


class Session:
    """One world under one policy, set up from the page's parameters.

    ``policies`` maps the picker's names to factories (:data:`PolicyFactory`); ``base``
    is the config the sliders start from and override."""

    def __init__(self, base: _core.Config, policies: dict[str, PolicyFactory], seed: int = 1) -> None:
        if not policies:
            raise ValueError("policies: expected at least one policy")
        self.base = base
        self.policies = policies
        self.seed = seed
        self.policy_name = next(iter(policies))
        self.params: dict[str, Any] = {k: getattr(base, k) for k in SLIDERS}
        self.beaconing = base.beacon_bonus > 0
        if not self.beaconing:
            self.params["beacon_bonus"] = 4.0
        self.setup()

    # ---- controls -------------------------------------------------------------------

    def setup(self, params: dict[str, Any] | None = None, policy: str | None = None) -> None:
        """Build the world anew (NetLogo's setup) with these slider values and policy.
        Raises ValueError/ConfigError with a message for the page on bad input, and then
        keeps the world, the values and the policy it had: a bad value is not kept to
        fail every later setup."""
        name = self.policy_name if policy is None else policy
        if name not in self.policies:
            raise ValueError(f"policy {name!r}: expected one of {', '.join(self.policies)}")
        if params is not None and not isinstance(params, dict):
            raise TypeError(f"params: expected an object of slider values, got {params!r}")
        values, beaconing = dict(self.params), self.beaconing
        for k, v in (params or {}).items():
            if k == "beaconing":
                beaconing = bool(v)
            elif k in SLIDERS:
                values[k] = page_number(f"params.{k}", v, whole=k == "num_carriers")
            else:
                raise ValueError(f"unknown parameter {k!r}; expected one of {', '.join([*SLIDERS, 'beaconing'])}")
        over = dict(values)
        if not beaconing:
            over["beacon_bonus"] = 0.0
        config = self.base.replace(**over)
        factory = self.policies[name]
        acting = None if factory is None else factory(config, self.seed)
        observation = getattr(acting, "observation", None)
        if observation is not None:
            config = config.replace(observation=observation)
        if acting is None:
            world: Any = _core.Simulation(config, seed=self.seed)
            obs = rewards = None
        else:
            world = _core.World(config, seed=self.seed)
            c, d = config.num_carriers, config.observation_size
            obs = np.zeros((c, d), dtype=np.float32)
            rewards = np.zeros(c, dtype=np.float32)
            world.reset(obs, seed=self.seed)
        # The new world is whole: only now does the session take it on.
        self.policy_name, self.params, self.beaconing = name, values, beaconing
        self.policy, self.config, self.world, self.obs, self.rewards = acting, config, world, obs, rewards
        self.history: list[dict[str, float]] = []
        self.done = False

    def advance(self, ticks: int, budget: float = FRAME_BUDGET) -> int:
        """Run ``ticks`` ticks, fewer if the run ends or once ``budget`` seconds have gone
        (in chunks that double from one tick, so a fast world reaches ``ticks`` in a few
        calls); at least one unless the run has ended. Returns the ticks run."""
        deadline = time.perf_counter() + budget
        start, chunk = self.world.ticks, 1
        while self.world.ticks - start < ticks and not self.done:
            self._run(min(chunk, ticks - (self.world.ticks - start)))
            chunk *= 2
            if time.perf_counter() >= deadline:
                break
        return self.world.ticks - start

    def _run(self, ticks: int) -> None:
        if self.policy is None:
            self.done = self.world.step(ticks)
            return
        for _ in range(ticks):
            actions = np.asarray(self.policy(self.obs), dtype=np.int64)
            terminated, truncated = self.world.step(actions, self.obs, self.rewards)
            if terminated or truncated:
                self.done = True
                break

    def toggle_beacon(self, pxcor: int, pycor: int, strength: float = 3.0) -> bool:
        """Place a beacon at the patch, or remove the one there; returns whether one is there now."""

        def there() -> bool:
            return any(b[0] == pxcor and b[1] == pycor for b in self.world.scenario["beacons"])

        self.world.set_beacon(int(pxcor), int(pycor), 0.0 if there() else float(strength))
        return there()  # (a strength of 0 places none)

    # ---- frames ---------------------------------------------------------------------

    def metrics(self) -> dict[str, float]:
        s = self.world.summary()
        return {k: float(s[k]) for k in ("miss_rate", "mean_latency", "service_throughput", "coverage_entropy")}

    def frame(self) -> bytes:
        """The world now as one binary message (see the module's docstring)."""
        w = self.world
        de, hz = np.asarray(w.phi_de), np.asarray(w.phi_hz)
        h, wd = de.shape
        scen = w.scenario
        flags = np.asarray(w.blocked, dtype=np.uint8).copy()
        if scen["walls"] is not None:
            flags |= np.asarray(scen["walls"], dtype=np.uint8) * 2
        min_px, min_py = -(wd // 2), -(h // 2)
        for x, y in scen["stations"]:
            flags[y - min_py, x - min_px] |= 4
        for x, y, _, active in scen["beacons"]:
            flags[y - min_py, x - min_px] |= 8 if active else 16

        def quantize(v: np.ndarray) -> tuple[np.ndarray, float]:
            lv = np.log1p(np.maximum(v, 0.0))
            top = float(lv.max())
            return (lv * (255.0 / top) if top > 0 else lv).astype(np.uint8), float(np.expm1(top))

        de8, de_max = quantize(de)
        hz8, hz_max = quantize(hz)
        car = np.asarray(w.carriers)
        carriers = np.zeros((len(car), 5), dtype=np.float32)
        carriers[:, :3] = car[:, :3]
        carriers[:, 3] = np.asarray(scen["failed"], dtype=np.float32)
        carriers[:, 4] = np.asarray(scen["charge"], dtype=np.float32)
        d = w.demands
        demands = (
            np.stack(
                [d["pxcor"], d["pycor"], d["remaining"] / np.maximum(d["required_time"], 1), d["beacon"]], axis=1
            ).astype(np.float32)
            if len(d["pxcor"])
            else np.zeros((0, 4), dtype=np.float32)
        )
        m = self.metrics()
        m["tick"] = float(w.ticks)
        self.history.append(m)
        header = {
            "tick": int(w.ticks),
            "w": wd,
            "h": h,
            "min_px": min_px,
            "min_py": min_py,
            "carriers": len(carriers),
            "demands": len(demands),
            "de_max": de_max,
            "hz_max": hz_max,
            "metrics": m,
            "wind": scen["wind"],
            "done": self.done,
            "policy": self.policy_name,
        }
        text = json.dumps(header).encode()
        text += b" " * (-len(text) % 4)
        grids = de8.tobytes() + hz8.tobytes() + flags.tobytes()
        grids += b"\0" * (-len(grids) % 4)
        return struct.pack("<I", len(text)) + text + grids + carriers.tobytes() + demands.tobytes()

    def hello(self) -> dict[str, Any]:
        """What the page needs before the first frame: the controls and their ranges."""
        return {
            "type": "hello",
            "policies": list(self.policies),
            "policy": self.policy_name,
            # A range holds the value the world has (a large world's carriers are more than
            # the slider's 200), which the page would otherwise clamp and send back.
            "sliders": {
                k: {"min": min(lo, self.params[k]), "max": max(hi, self.params[k]), "step": st, "value": self.params[k]}
                for k, (lo, hi, st) in SLIDERS.items()
            },
            "beaconing": self.beaconing,
            "max_ticks_per_frame": MAX_TICKS_PER_FRAME,
        }


def create_app(base: _core.Config, policies: dict[str, PolicyFactory], seed: int = 1) -> Any:
    """The ASGI app: ``/`` the page, ``/static/*`` its script, ``/ws`` a session."""
    from starlette.applications import Starlette
    from starlette.responses import FileResponse
    from starlette.routing import Mount, Route, WebSocketRoute
    from starlette.staticfiles import StaticFiles
    from starlette.websockets import WebSocket, WebSocketDisconnect

    async def page(request: Any) -> FileResponse:
        return FileResponse(STATIC / "index.html")

    async def session_socket(ws: WebSocket) -> None:
        await ws.accept()
        session = await asyncio.to_thread(Session, base, policies, seed)
        await ws.send_text(json.dumps(session.hello()))
        await ws.send_bytes(session.frame())
        running, ticks_per_frame = False, 1
        try:
            while True:
                start = time.perf_counter()
                if running and not session.done:
                    await asyncio.to_thread(session.advance, ticks_per_frame)
                    await ws.send_bytes(session.frame())
                    wait = max(0.0, 1.0 / MAX_FPS - (time.perf_counter() - start))
                    try:
                        text = await asyncio.wait_for(ws.receive_text(), timeout=wait or 1e-4)
                    except TimeoutError:
                        continue
                else:
                    running = False
                    text = await ws.receive_text()
                # Whatever the page sends, a bad message is answered with an error for
                # the page and the session goes on.
                cmd = None
                try:
                    msg = page_message(text)
                    cmd = msg["cmd"]
                    if cmd == "setup":
                        await asyncio.to_thread(session.setup, msg.get("params"), msg.get("policy"))
                        running = False
                        await ws.send_bytes(session.frame())
                    elif cmd == "go":
                        running = bool(msg.get("on", not running))
                    elif cmd == "step":
                        await asyncio.to_thread(session.advance, 1)
                        await ws.send_bytes(session.frame())
                    elif cmd == "speed":
                        n = page_number("speed: ticks_per_frame", msg.get("ticks_per_frame"), whole=True)
                        ticks_per_frame = max(1, min(MAX_TICKS_PER_FRAME, n))
                    elif cmd == "beacon":
                        x, y = (page_number(f"beacon: {k}", msg.get(k), whole=True) for k in ("x", "y"))
                        session.toggle_beacon(x, y, page_number("beacon: strength", msg.get("strength", 3.0)))
                        if not running:
                            await ws.send_bytes(session.frame())
                    else:
                        raise ValueError(f"unknown command {cmd!r}")
                except (ValueError, KeyError, TypeError, RuntimeError, MemoryError) as e:
                    # RuntimeError: SetupError (a world whose carriers cannot be placed) and
                    # a policy's own; MemoryError: a world too large for this machine.
                    await ws.send_text(json.dumps({"type": "error", "message": str(e)}))
                    if cmd == "setup":  # the controls back to the values the world has
                        await ws.send_text(json.dumps(session.hello()))
        except WebSocketDisconnect:
            return

    return Starlette(
        routes=[
            Route("/", page),
            Mount("/static", StaticFiles(directory=STATIC), name="static"),
            WebSocketRoute("/ws", session_socket),
        ]
    )


def check_port(host: str, port: int) -> None:
    """Raise OSError with a clear message if ``host:port`` cannot be bound."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((host, port))
        except OSError as e:
            # A name that does not resolve, or an address that is not this machine's, is
            # the host's fault, not the port's.
            if isinstance(e, socket.gaierror) or e.errno == errno.EADDRNOTAVAIL:
                raise OSError(
                    f"--host {host}: not an address of this machine ({e.strerror}); "
                    "expected 127.0.0.1, 0.0.0.0 or one of its own addresses"
                ) from None
            raise OSError(
                f"port {port} on {host} is in use or not available ({e.strerror}); pick another with --port"
            ) from None


def serve(
    config: _core.Config | str | os.PathLike[str] | None,
    policies: dict[str, PolicyFactory],
    *,
    host: str = "127.0.0.1",
    port: int = 8000,
    open_browser: bool = True,
    seed: int = 1,
) -> None:
    """Serve the view at http://host:port/ until Ctrl-C (then it stops within a second)."""
    try:
        import uvicorn
    except ImportError as e:
        raise ImportError("xsycon view needs the view extra: pip install 'xsycon[view]'") from e
    base = resolve_config(config, {})
    check_port(host, port)
    app = create_app(base, policies, seed)
    url = f"http://{host}:{port}/"
    print(f"xsycon view: {url}  (Ctrl-C to stop)", flush=True)
    if open_browser:
        import threading
        import webbrowser

        threading.Timer(0.8, webbrowser.open, args=(url,)).start()
    uvicorn.run(app, host=host, port=port, log_level="warning", timeout_graceful_shutdown=1)
    print("xsycon view: stopped", flush=True)
