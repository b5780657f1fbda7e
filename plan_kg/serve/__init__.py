"""``plan-kg serve``: a resident planner behind a JSON API (``/v1``) and a web page (``/``).

``app`` is the HTTP application, ``pool`` the queue of planner worker processes, ``library`` every call into
plan-kg's own library (one small function each), ``client`` what ``plan-kg plan`` uses to reach a running
server. This module stays import-light: the client imports it, and must start in a fraction of a second.
"""

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 7526  # P-L-A-N on a phone's keypad
TOKEN_ENV = "PLAN_KG_SERVE_TOKEN"  # the token a server on another address requires, and clients send
SERVER_ENV = "PLAN_KG_SERVER"  # the server ``plan-kg plan`` uses
API = "/v1"
