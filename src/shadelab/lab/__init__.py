"""``shadelab lab``: the lighting lab in the browser.

The server renders with shadelab's public API (``load_scene``, ``api.with_overrides``, ``render``,
``brdf.from_spec``, ``analysis``); the page (trame, trame-rca, trame-vuetify) shows frames and sends
input. No BRDF or lighting formula runs in the page.
"""

LAB_PACKAGES = ("trame", "trame_rca", "trame_vuetify")
HEADLESS_CHROMIUM = "/usr/bin/chromium"
HEADLESS_CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)
"""Debian's chromium, as the lab's browser tests and benchmark drive it (through playwright): headless,
and without the background connections that a machine with no network refuses."""
INSTALL_HINT = "the lab needs trame, trame-rca and trame-vuetify: pip install 'shadelab[lab]'"


def missing_packages() -> list[str]:
    """The lab's packages that cannot be imported."""
    import importlib.util

    return [name for name in LAB_PACKAGES if importlib.util.find_spec(name) is None]
