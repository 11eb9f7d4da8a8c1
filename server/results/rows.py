"""The rows each recipe's command output gives the README's table (pure functions of the output).

Each quotes the command's own JSON; a key an older output lacks shows as '?'."""

from __future__ import annotations

from typing import Any

from server.results.recipe import Row


def _f(x: Any, fmt: str = ".2f") -> str:
    """A number in ``fmt``, or '?' when the output has none (an older command's JSON)."""
    return "?" if x is None else format(x, fmt)


def walk_rows(o: dict) -> list[Row]:
    cycles = o.get("cycles", [])
    on = sum(c.get("true_class") == "On" for c in cycles)
    return [
        (
            f"walk, {o['world']}, {o['seconds']:.0f} s, turn 0",
            f"{o['distance_m']:.2f} m, heading change {o['heading_change_deg']:+.2f}°, max roll "
            f"{o['max_roll_deg']:.1f}°, max pitch {o['max_pitch_deg']:.1f}°, {on} of {len(cycles)} cycles On",
            "≥ 2 m, < 10°",
        ),
        ("simulator, no camera (the walk above)", f"{o['real_time_factor']:.1f}x real time", "faster than real time"),
    ]


def verge_rows(o: dict) -> list[Row]:
    return [
        (
            "onto the +3 cm gravel verge (park-gravel, 60° to the road)",
            f"max roll {o['max_roll_deg']:.1f}°, max pitch {o['max_pitch_deg']:.1f}°; "
            f"{o['unreachable_ticks']} gait ticks with a leg target out of reach",
            "< 10°",
        )
    ]


def camera_rows(o: dict) -> list[Row]:
    return [
        (
            f"simulator, camera 320x240 at 10 Hz, {o['world']}, {o['seconds']:.0f} s (the runtime in lockstep)",
            f"{o['real_time_factor']:.1f}x real time",
            "≥ 1x; lockstep ≥ 2x",
        )
    ]


def vision_rows(o: dict) -> list[Row]:
    fps, cpu = o["fps"], o.get("cpu_fps", {})
    size = f"{o['width']}x{o['height']}"
    return [
        (
            f"vision as the runtime runs it (frame → mask → path → steering → quality; colour relearnt every "
            f"{o['colour_refresh_frames']} frames, §4.3.1), {size}, one thread: intrinsic / colour",
            f"{fps['intrinsic']:.0f} / {fps['colour']:.0f} frames/s wall clock, {_f(cpu.get('intrinsic'), '.0f')} / "
            f"{_f(cpu.get('colour'), '.0f')} per CPU second ({o['frames']} frames)",
            "≥ 300 each (seed: 15 / 20 on an Odroid U3)",
        ),
        (f"θ calibration, one {size} frame, 181 angles", f"{o['calibrate_ms']:.0f} ms", "≤ 100 ms"),
        (
            "synthetic two-illuminant scene: θ error",
            f"{_f(o.get('theta_error_deg'), '.1f')}° (θ {o['theta_deg']:.1f}°, "
            f"true {_f(o.get('theta_true_deg'), '.1f')}°)",
            "≤ 3°",
        ),
    ]


def photos_rows(o: dict) -> list[Row]:
    rows = []
    for key, what in (("shadowed", "shadowed"), ("not_shadowed", "not shadowed")):
        g = o["summary"].get(key)
        if g:
            rows.append(
                (
                    f"road IoU on the shared real photographs in `{o['folder_shown']}`, {what} (lower half): "
                    "intrinsic / colour",
                    f"{g['intrinsic']:.3f} / {g['colour']:.3f} ({g['n']} images)",
                    "intrinsic > colour" if key == "shadowed" else "",
                )
            )
    return rows


def terrain_rows(o: dict) -> list[Row]:
    t, f, p = o["total_ms"], o["features_ms"], o["predict_ms"]
    return [
        (
            "terrain features + prediction per gait cycle",
            f"{t['median']:.2f} ms median, {t['p95']:.2f} ms p95 (features {f['median']:.2f}, prediction "
            f"{p['median']:.2f} ms median; {o['cycles']} cycles)",
            f"≤ {o['target_ms']:g} ms",
        )
    ]


def bus_rows(o: dict) -> list[Row]:
    return [
        (
            f"bus emulator at {o['baud'] / 1e6:g} Mbaud: front-leg sweeps",
            f"{o['front_leg_hz']:.0f} Hz ({o['reads_per_s']:.0f} reads/s; all 18 servos {o['all_servos_hz']:.0f} Hz; "
            f"{o['timeouts']} timeouts, {o['corrupt']} corrupt)",
            "≥ 100 Hz (seed: ~20 Hz)",
        )
    ]


def serve_rows(o: dict) -> list[Row]:
    extras = "rerun" if o.get("rerun") else "no rerun"
    return [
        (
            f"gait tick lateness, {o['dashboard_clients']} dashboard clients + REST at {o['rest_poll_hz']:g} Hz + "
            f"{extras}, {o['seconds']:.0f} s",
            f"p99 {o['tick_lateness_p99_ms']:.1f} ms (p50 {o['tick_lateness_p50_ms']:.1f}, max "
            f"{o['tick_lateness_max_ms']:.0f}); gait {o['gait_rate_hz']:.1f} Hz; REST p50 / p99 "
            f"{_f(o.get('rest_p50_ms'), '.0f')} / {_f(o.get('rest_p99_ms'), '.0f')} ms",
            "p99 ≤ 5 ms",
        )
    ]


def _browser_error(b: object) -> str:
    """What went wrong in the browsers' process, said before the figures ('' when nothing did)."""
    if not isinstance(b, dict):
        return ""
    if "error" not in b:  # the process ran; only its screenshot may have failed
        shot = b.get("screenshot_error")
        return f"the rerun viewer's screenshot was not taken ({str(shot).replace('|', '/')}); " if shot else ""
    lines = [ln.strip() for ln in str(b["error"]).splitlines() if ln.strip()]
    last = next((ln for ln in reversed(lines) if "error" in ln.lower()), lines[-1] if lines else "no output")
    return f"the browsers' process ended in an error ({last.replace('|', '/')}); "


def serve_long_rows(o: dict) -> list[Row]:
    on, frac = o.get("cycles_classified_on_road"), o.get("predicted_on_fraction")
    named = "?" if frac is None or on is None else f"{round(frac * on)} of {on}"
    b = o.get("browsers")
    browsers = "headless Chromium on the dashboard, teleop and rerun pages, " if b else ""
    return [
        (
            f"the live service for {o['seconds']:.0f} s walking {o['world']}, {browsers}"
            f"REST at {o['rest_poll_hz']:g} Hz",
            f"{_browser_error(b)}**{named}** classified on-road cycles predicted On; "
            f"gait {o['gait_rate_hz']:.1f} Hz of robot time, {o['gait_ticks_per_wall_s']:.1f} ticks per wall second "
            f"(the world at {o['real_time_factor']:.2f}x real time); "
            f"tick lateness p50 {o['tick_lateness_p50_ms']:.1f} ms, p99 {o['tick_lateness_p99_ms']:.0f} ms; "
            f"REST p50 / p99 {_f(o.get('rest_p50_ms'), '.0f')} / {_f(o.get('rest_p99_ms'), '.0f')} ms",
            "≥ 95 % On",
        )
    ]


def soak_rows(o: dict) -> list[Row]:
    faults = "; ".join(f"{f['fault']} → {f['bus_health']}, halted {f['gait_halted']}" for f in o.get("bus_faults", []))
    return [
        (
            f"soak, {o['seconds']:.0f} s: the live service under load and faults",
            f"{o['crashes']} crashes; {o['commands_sent']} commands sent, {o['commands_refused']} refused, "
            f"{o['commands_lost']} lost; {o['rest_polls']} status polls; {o['camera_faults']} camera faults, "
            f"{o['pushes']} pushes; RSS {o['rss_start_mb']:.0f} → {o['rss_end_mb']:.0f} MB; tick lateness p99 "
            f"{o['tick_lateness_p99_ms']:.0f} ms; {o['stops_halted']} of {o['stops']} stops halted, "
            f"{o['stops_within_one_tick']} at the first gait tick after the answer; bus faults: {faults or 'none'}",
            "0 crashes, 0 lost, stop within one gait tick, safe state after each bus fault",
        )
    ]


def terrain_model_rows(o: dict) -> list[Row]:
    recall = ", ".join(f"{k} {v * 100:.1f}" for k, v in o.get("per_class_recall", {}).items())
    return [
        (
            f"terrain model rebuilt from nothing ({len(o.get('sessions', []))} recipe sessions on Ray, "
            "then two-fold CV)",
            f"CV {o['accuracy'] * 100:.1f} % (recall {recall} %; {o['n_cycles']} gait cycles)",
            "≥ 96.2 % (Table 5.1)",
        )
    ]


def learn_rows(o: dict) -> list[Row]:
    kept = [r for r in o.get("rounds", []) if not r.get("repeated")]  # a repeated or faulted try is set aside
    rounds = [r for r in kept if r.get("phase") != "validate"]
    walk = [r for r in kept if r.get("phase") == "validate"]
    n = sum(r["cycles"] for r in rounds)
    on = sum(r["on_terrain_by_ground_truth"] for r in rounds)
    acc = o.get("result", {}).get("cv_accuracy")
    per = rounds[0]["cycles"] if rounds else 0
    val = o.get("validation_accuracy")
    validation = (
        f"; validation walk ({sum(r['cycles'] for r in walk)} cycles with turning steps) "
        f"{_f(val * 100, '.1f')} %, γ {o.get('svm_gamma')} and C {o.get('svm_c')} chosen on it"
        + (f" (below learning.min_validation_accuracy: {o['state']})" if o.get("state") == "review" else "")
        if val is not None
        else ""
    )
    return [
        (
            f"learning wizard, {o.get('drive') or 'semi-autonomous'}, {len(rounds)} terrains x {per} cycles "
            f"({o.get('world')}, seed {o.get('seed')})",
            f"{o['wall_s']:.0f} s wall; {on} of {n} cycles on their terrain; "
            f"CV {_f(None if acc is None else acc * 100, '.1f')} %{validation}",
            "",
        )
    ]


def fuzz_rows(o: dict) -> list[Row]:
    return [
        (
            "REST fuzzing, schemathesis on the sim runtime, stateless + stateful (0 server errors and 0 "
            "undocumented answers are the test's assertions)",
            f"{_f(o.get('schemathesis_requests'), '.0f')} requests; {o['passed']} tests passed, {o['failed']} failed "
            f"(pytest {o['pytest_s']:.0f} s)",
            "0 / 0",
        )
    ]


def sim_shadow_rows(o: dict) -> list[Row]:
    return [
        (
            "sim frame of park-curved with a tree shadow across the road: IoU intrinsic / colour (the test prints it)",
            f"{_f(o.get('intrinsic'), '.2f')} / {_f(o.get('colour'), '.2f')} "
            f"({o['passed']} tests passed, {o['failed']} failed)",
            "intrinsic > colour",
        )
    ]


def suite_rows(o: dict) -> list[Row]:
    m, s = divmod(round(o["pytest_s"]), 60)
    return [
        (
            "the whole test suite on both cores (what `make test` runs after the lint)",
            f"{o['passed']} passed, {o['failed']} failed, {o['skipped']} skipped; pytest {m} min {s:02d} s",
            "≤ 10 min",
        )
    ]


def roads_block(o: dict) -> str:
    from server.experiments.roads_table import markdown

    return markdown(o["table"])


def roads_rows(
    o: dict, what: str = "the seed's experiments in the simulator: scenarios x controllers x seeds, lockstep, on Ray"
) -> list[Row]:
    reused = (
        f"**{o['skipped']} of the runs read back from {o.get('out', 'the results file')}, of earlier code maybe**; "
        if o["skipped"]
        else ""
    )
    return [
        (
            what,
            f"{o['runs']} runs, {reused}{o['wall_s']:.0f} s wall with {o['workers'] or 'all'} workers; the table below",
            "",
        )
    ]


def roads_speed_rows(o: dict) -> list[Row]:
    return roads_rows(
        o, "the seed's forward speed v = c_v · path length against a constant gait.default_speed_m_s (settings grid)"
    )


def seed_roads_rows(o: dict) -> list[Row]:
    return roads_rows(
        o, "the whole suite in the seed's own configuration (server/configs/seed.toml), all three controllers"
    )


def touch_seeds_rows(o: dict) -> list[Row]:
    return roads_rows(
        o, "the four scenarios where touch steers (lid, darkness, both false positives): five seeds, three controllers"
    )


def blind_rows(o: dict) -> list[Row]:
    """Blind tactile following from ±20° (the seed's Fig. 5.4): on the road at the end, final heading."""
    finals = [e for g in o["table"] for e in g["final_heading_error_deg"]]
    ended = sum(g["ended_on_road"] for g in o["table"])
    within = sum(abs(e) <= 10 for e in finals)
    return [
        (
            "blind tactile following on park-straight from ±20° (scenarios askew-left, askew-right), 200 s each",
            f"{ended} of {o['runs']} runs end on the road, {within} of {len(finals)} within 10° of the road's "
            f"direction; the table below",
            "all on the road, all within 10°",
        )
    ]
