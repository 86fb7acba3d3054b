"""Dask's dashboard for the local cluster, started by the first request for it rather than with the cluster.

The dashboard is bokeh's, and importing it costs about a second of CPU in
the sweep process, paid before the first member starts, on every sweep,
watched or not. So the local cluster's scheduler starts its HTTP server at
the address the sweep prints (its JSON, health and info pages work from
the start), and this module's handler takes every path those pages leave
unrouted. The first request
connects Dask's own bokeh dashboard, as the scheduler would have at start
(``distributed.dashboard.scheduler.connect``), takes this handler out of the
routing, and redirects to the same address, which bokeh then serves.

Handlers run on the scheduler's event loop, one at a time, so the dashboard
is connected once however many requests arrive together.
"""

from __future__ import annotations

from tornado import web

from distributed.http.utils import RequestHandler


class ConnectDashboard(RequestHandler):
    def get(self, *_: str) -> None:
        try:
            connect(self.server)
        except ImportError as exc:  # bokeh missing or of a version Dask refuses: say so, as Dask's own page does
            self.set_status(503)
            self.write(f"<p>No Dask dashboard: {exc}</p>")
            return
        self.redirect(self.request.uri)


def connect(scheduler) -> None:
    """Dask's dashboard on ``scheduler``'s HTTP server, once; the stand-in application leaves its routing."""
    application = scheduler.http_application
    stand_ins = [app for app in application.applications if getattr(app, "packbed_stand_in", False)]
    if not stand_ins:
        return
    from distributed.dashboard.scheduler import connect as connect_dashboard

    connect_dashboard(application, scheduler.http_server, scheduler)
    for app in stand_ins:
        application.applications.remove(app)


def install(scheduler) -> None:
    """Route every path the scheduler's own pages leave unrouted to :class:`ConnectDashboard` until it runs.

    A separate application consulted after the scheduler's routes, as Dask's
    bokeh application is: the dashboard, once connected, is found where the
    stand-in was.
    """
    stand_in = web.Application([(r"/.*", ConnectDashboard, {"dask_server": scheduler})])
    stand_in.packbed_stand_in = True
    scheduler.http_application.add_application(stand_in)
