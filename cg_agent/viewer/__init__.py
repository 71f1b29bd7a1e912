"""``cg-agent view``: watch a CG controller play AII or HCT in the browser and reroute its graph by hand.

``state.ViewerSession`` is the episode (plain Python, no web framework); ``server`` serves it as one
self-contained page over a websocket (Starlette + uvicorn, the ``viewer`` extra) on 127.0.0.1.
"""
