"""``xsycon view``: the NetLogo interface for xsycon, live in the browser.

A local Starlette (ASGI) app served by uvicorn: the page (one static HTML file and one
small script, no build step) talks to the simulation over a websocket; each frame is
one binary message of typed arrays drawn on a canvas. See :func:`serve` and
docs/view.md."""

from xsycon_env.view.server import PolicyFactory, Session, create_app, serve

__all__ = ["PolicyFactory", "Session", "create_app", "serve"]
