"""Real-time tip streaming for robotic navigation: a tracker behind a ZeroMQ PUB socket,
a REQ/REP control socket, and the subscriber a controller calls."""

from app.stream.messages import TipMessage
from app.stream.subscriber import StreamControl, TipSubscriber

__all__ = ["TipMessage", "TipSubscriber", "StreamControl"]
