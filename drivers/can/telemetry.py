"""The CAN driver's telemetry link: status, events and commands of the daemon on Zenoh (the
driver's own ``telemetry:`` session settings, else the config's ``zenoh:`` section)."""
from __future__ import annotations


def check_telemetry(telemetry, source: str, key_path: str, fail):
    """``telemetry``: true (the zenoh: section or defaults), false (no link) or session settings."""
    if not isinstance(telemetry, (bool, dict)):
        raise fail("telemetry", "expected true, false or Zenoh session settings")
    if isinstance(telemetry, dict):
        from drivers.zenoh import ZenohSettings
        ZenohSettings.parse(telemetry, source, key_path)
    return telemetry


def telemetry_link(telemetry, ctx):
    """The Zenoh link of a CAN driver (``ctx``: rtcore.contracts.driver.DriverContext), or None."""
    if telemetry is False:
        return None
    from drivers.zenoh import ZenohLink, ZenohSettings

    tparams = telemetry if isinstance(telemetry, dict) else ctx.section("zenoh")
    zs = ZenohSettings.parse(ctx.zenoh_params(tparams), ctx.source, f"{ctx.key}.telemetry")
    link = ZenohLink(ctx.target.name, ctx.target.n, zs, blocking=ctx.lockstep)
    link.info_provider = ctx.info_provider
    return link
