"""The review UI in the browser, built on viser.

Thin by design: every widget forwards to the domain (``annotations.store`` for
decisions, ``tracker.propagate`` for proposals, ``exporters`` for output) and
holds no protocol logic. One ``ClientSession`` per connected browser.
"""
