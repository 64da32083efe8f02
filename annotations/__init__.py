"""The domain: sequences and their frames, LabelMe readings, the double-confirmation
protocol and the review store. Knows nothing of the browser."""

from annotations.boxes import Box
from annotations.errors import BadInputError, ConflictError, TiptrackError, UnsupportedEncodingError

__all__ = ["Box", "BadInputError", "ConflictError", "TiptrackError", "UnsupportedEncodingError"]
