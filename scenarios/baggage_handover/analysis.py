"""Task metrics of baggage_handover: the per-tick log of an episode, the Table II scoring
of one interaction, and the summaries over trials."""

from __future__ import annotations

import numpy as np

from lfd_drake.learning.handover.blend import BLEND_INFO
from lfd_drake.learning.handover.sequencer import PHASES
from lfd_drake.partners.handover_user import USER_PHASES

BEHAVIOURS = ("take", "scan", "give", "wave")
COOPERATIVE = ("take", "give", "wave")
#: The paper's Table II (completion %, mean response s).
PAPER = {"pahmm": {"take": 100, "scan": 100, "give": 87, "wave": 100},
         "hrihmm": {"take": 40, "scan": 100, "give": 27, "wave": 13}}
PAPER_RESPONSE = {"pahmm": {"take": 2.0, "give": 1.0, "wave": 0.9},
                  "hrihmm": {"take": 1.3, "give": 1.8, "wave": 5.1}}
#: A bag below this height, held by nobody, has been dropped (m).
DROP_Z = 0.25
#: The scan counts if the bag centre came this close to the head camera (m).
SCAN_RADIUS_M = 1.0
#: Contact force between Baxter and the user above which it is a collision (N).
COLLISION_N = 20.0
#: The wave counts if the left pad rose this far above its rest height for 0.5 s (m).
WAVE_RISE_M = 0.25


class EpisodeLog:
    """Per-tick records of one episode (the loop calls :meth:`record` at 30 Hz)."""

    def __init__(self, station):
        self.st = station
        self.rows = []
        self.pairs = {}  # (Baxter body, user body) -> largest contact force (N)
        plant = station.plant
        self._bag = plant.GetBodyByName("bag", station.instances["bag"])
        self._left = plant.GetFrameByName("left_gripper_frame", station.instances["baxter"])
        self._bx, self._us = station.instances["baxter"], station.instances["user"]
        self._grip = plant.GetFrameByName("robot_grip", station.instances["bag"])
        self._pad = station.supervisor._frames[0]

    def record(self, root, h) -> str:
        """Appends one row; returns ``"running"`` or why the episode is over."""
        st, plant = self.st, self.st.plant
        pc = plant.GetMyContextFromRoot(root)
        t = root.get_time()
        ph = int(h.sequencer.GetOutputPort("phase").Eval(
            h.sequencer.GetMyContextFromRoot(root))[0])
        uph = int(h.user.GetOutputPort("user_phase").Eval(h.user.GetMyContextFromRoot(root))[0])
        beh = float(h.recogniser.GetOutputPort("behaviour").Eval(
            h.recogniser.GetMyContextFromRoot(root))[0])
        info = h.blender.GetOutputPort("blend_info").Eval(h.blender.GetMyContextFromRoot(root))
        grasp = st.supervisor.get_output_port().Eval(st.supervisor.GetMyContextFromRoot(root))
        p_bag = self._bag.EvalPoseInWorld(pc).translation() + [0.0, 0.0, 0.15]
        left_z = self._left.CalcPoseInWorld(pc).translation()[2]
        q = plant.GetPositions(pc)[st.baxter_q_index]
        over = float(np.max(np.maximum(st.limits["lower"] - q, q - st.limits["upper"])))
        force = 0.0
        cr = plant.get_contact_results_output_port().Eval(pc)
        for i in range(cr.num_point_pair_contacts()):
            c = cr.point_pair_contact_info(i)
            a = plant.get_body(c.bodyA_index()).model_instance()
            b = plant.get_body(c.bodyB_index()).model_instance()
            if {a, b} == {self._bx, self._us}:
                f = float(np.linalg.norm(c.contact_force()))
                force = max(force, f)
                names = [plant.get_body(i).name() for i in (c.bodyA_index(), c.bodyB_index())]
                key = "/".join(names if a == self._bx else names[::-1])
                self.pairs[key] = max(self.pairs.get(key, 0.0), f)
        grip = self._grip.CalcPoseInWorld(pc).translation()
        pad = self._pad.CalcPoseInWorld(pc).translation()
        palm_grip = st.supervisor.distances(plant.GetPositionsAndVelocities(pc))[1]
        self.rows.append([t, ph, uph, beh, *info, *grasp, *p_bag, left_z, over, force, *grip,
                          *pad, palm_grip])
        if PHASES[ph] == "done":
            return "done"
        if USER_PHASES[uph] == "end" and h.user.user_state(
                h.user.GetMyContextFromRoot(root))["gave_up"]:
            return "gave_up"
        if grasp[0] < 0.5 and grasp[1] < 0.5 and p_bag[2] < DROP_Z:
            return "dropped"
        return "running"

    COLUMNS = ("t", "phase", "user_phase", "behaviour", *BLEND_INFO, "robot_holds",
               "user_holds", "bag_x", "bag_y", "bag_z", "left_pad_z", "limit_excess",
               "user_contact_n", "grip_x", "grip_y", "grip_z", "pad_x", "pad_y", "pad_z",
               "palm_grip_m")

    def arrays(self) -> dict:
        a = np.array(self.rows, dtype=float).reshape(-1, len(self.COLUMNS))
        out = {c: a[:, i] for i, c in enumerate(self.COLUMNS)}
        out["contact_pairs"] = dict(self.pairs)
        return out


def score_episode(config, out: dict, station) -> dict:
    """Table II of one interaction: per behaviour ``completed`` (True / False / None for
    not attempted), ``response_time_s`` (from the user's behaviour onset to the start of
    the robot's response) and the failure cause."""
    from lfd_drake.systems.stations.baggage import CAMERA_P_W

    seq, user = out["sequencer"], out["user"]
    onset, start, s_end = user["onset"], seq["start"], seq["end"]
    t = out["t"]
    dropped = bool(np.any((out["robot_holds"] < 0.5) & (out["user_holds"] < 0.5) &
                          (out["bag_z"] < DROP_Z)))
    cam = np.asarray(CAMERA_P_W)
    bag = np.stack([out["bag_x"], out["bag_y"], out["bag_z"]], axis=1)
    collision = bool(np.any(out["user_contact_n"] > COLLISION_N))
    nxt = {"take": "scan", "scan": "give", "give": "wave", "wave": None}
    res, failed_before = {}, False
    for b in BEHAVIOURS:
        if failed_before:
            res[b] = {"completed": None, "response_time_s": None, "cause": None}
            continue
        ok, rt = False, None
        if b in COOPERATIVE and b in onset and b in start:
            rt = float(start[b] - onset[b])
        if b == "take":
            ok = "take" in s_end and s_end["take"] - onset.get("take", np.inf) <= \
                config.give_up_s
        elif b == "scan":
            sel = (t >= start.get("scan", np.inf)) & (t <= s_end.get("scan", -np.inf))
            ok = "scan" in s_end and bool(np.all(out["robot_holds"][sel] > 0.5)) and \
                bool(sel.any()) and float(np.min(np.linalg.norm(bag[sel] - cam, axis=1))) <= \
                SCAN_RADIUS_M
        elif b == "give":
            ok = "give" in s_end and s_end["give"] - onset.get("give", np.inf) <= \
                config.give_up_s and bool(out["user_holds"][-1] > 0.5)
        elif b == "wave":
            sel = t >= start.get("wave", np.inf)
            rise = out["left_pad_z"] - out["left_pad_z"][0]
            ok = rt is not None and rt <= config.give_up_s and \
                float(np.sum(rise[sel] > WAVE_RISE_M)) / 30.0 >= 0.5
        cause = None
        if not ok:
            # the response's window: from its start to the next response's start
            win = (t >= start.get(b, np.inf)) & (t < start.get(nxt[b], np.inf))
            refused = any(v > 0 for k, v in seq["refusals"].items() if k != b)
            cause = ("bag_dropped" if dropped else
                     "collision" if np.any(out["user_contact_n"][win] > COLLISION_N) else
                     "joint_limit" if np.any(out["limit_excess"][win] > 0.02) else
                     "wrong_behaviour" if refused and b not in start else "time_out")
            failed_before = True
        res[b] = {"completed": bool(ok), "response_time_s": rt, "cause": cause}
    ik = np.asarray(out["ik_ms"], dtype=float)
    return {"behaviours": res, "refusals": dict(seq["refusals"]), "dropped": dropped,
            "collision": collision, "max_user_contact_n": float(np.max(out["user_contact_n"])),
            "contact_pairs_n": {k: round(v, 1) for k, v in out["contact_pairs"].items()},
            "bag_in_user_hand": bool(out["user_holds"][-1] > 0.5 and
                                     out["robot_holds"][-1] < 0.5),
            "gave_up": user["gave_up"], "sim_s": float(out["sim_s"]),
            "wall_s": float(out["wall_s"]),
            "ik_ms_median": float(np.median(ik)) if len(ik) else None,
            "w_min": float(np.min(out["w"])), "w_max": float(np.max(out["w"])),
            "faults": int(np.sum(out["fault"] > 0.5)),
            "ik_failures": int(np.sum(out["ik_ok"] < 0.5))}


def table(trials: list[dict]) -> dict:
    """Completion (%, over attempted-or-not trials: '-' counts as not completed) and
    response times of one row of trials."""
    comp, rt, attempted, causes = {}, {}, {}, {}
    for b in BEHAVIOURS:
        vals = [t["behaviours"][b]["completed"] for t in trials]
        comp[b] = 100.0 * sum(v is True for v in vals) / max(len(vals), 1)
        attempted[b] = sum(v is not None for v in vals)
        for t in trials:
            c = t["behaviours"][b]["cause"]
            if c:
                causes[f"{b}:{c}"] = causes.get(f"{b}:{c}", 0) + 1
    times = [t["behaviours"][b]["response_time_s"] for t in trials for b in COOPERATIVE
             if t["behaviours"][b]["response_time_s"] is not None]
    for b in COOPERATIVE:
        v = [t["behaviours"][b]["response_time_s"] for t in trials
             if t["behaviours"][b]["response_time_s"] is not None]
        rt[b] = float(np.mean(v)) if v else None
    return {"completion": comp, "attempted": attempted, "failures": causes,
            "response_time_s": {"mean": float(np.mean(times)) if times else None,
                                "std": float(np.std(times)) if times else None,
                                "per_behaviour": rt},
            "n": len(trials),
            "refusals": int(sum(sum(t["refusals"].values()) for t in trials)),
            "bag_in_user_hand": sum(bool(t["bag_in_user_hand"]) for t in trials)}


def summarise(rows: dict, ablation: dict, robust: dict) -> dict:
    """The report's metrics (keys in docs/scenarios/baggage_handover.md)."""
    tabs = {k: table(v) for k, v in rows.items()}
    out = {"completion": {k: v["completion"] for k, v in tabs.items()},
           "response_time_s": {k: {"mean": v["response_time_s"]["mean"],
                                   "std": v["response_time_s"]["std"],
                                   **{b: x for b, x in
                                      v["response_time_s"]["per_behaviour"].items()}}
                               for k, v in tabs.items()},
           "failures": {k: v["failures"] for k, v in tabs.items()},
           "attempted": {k: v["attempted"] for k, v in tabs.items()},
           "refusals": {k: v["refusals"] for k, v in tabs.items()},
           "n_trials": {k: v["n"] for k, v in tabs.items()},
           "paper": {"completion": PAPER, "response_time_s": PAPER_RESPONSE,
                     "response_mean_s": 1.33, "response_std_s": 1.03},
           "per_trial": {k: [{"participant": t["participant"], "location": t["location"],
                              **{b: t["behaviours"][b] for b in BEHAVIOURS}} for t in v]
                         for k, v in rows.items()}}
    if ablation:
        out["ablation"] = {k: table(v) for k, v in ablation.items()}
    if robust:
        out["robustness"] = {k: table(v) for k, v in robust.items()}
    rtf = [t["sim_s"] / t["wall_s"] for v in rows.values() for t in v if t["wall_s"] > 0]
    out["real_time_factor"] = float(np.median(rtf)) if rtf else None
    return out


def timing(config, models) -> dict:
    """``blender_step_us`` and ``ik_solve_ms``: the IK blender's tick and one IK solve,
    timed here on the quick scene (the first participant at the middle location)."""
    from lfd_drake.eval.timing import per_call_us
    from lfd_drake.learning.handover import baxter_key_pose_retarget
    from lfd_drake.partners.performers import BAXTER_REACH
    from lfd_drake.systems.controllers.ik_blender import IKBlender
    from lfd_drake.systems.stations.handover import MakeHandoverStation

    _, st = MakeHandoverStation(height_m=1.75, location=(1.2, 0.0), seed=0)
    bl = IKBlender(st, baxter_key_pose_retarget(), models.d_table,
                   (models.scan_theta, models.scan_times_s), D=config.D)
    target = bl.pad_position(BAXTER_REACH) + [0.05, 0.03, 0.02]
    times = []
    import time as _t
    for i in range(30):
        s = _t.perf_counter()
        bl.solve_ik(target + 0.01 * np.sin(i) * np.ones(3), BAXTER_REACH)
        times.append(1e3 * (_t.perf_counter() - s))
    ctx = bl.CreateDefaultContext()
    x = st.plant.GetPositions(st.plant.CreateDefaultContext())
    bl.GetInputPort("plant_state").FixValue(ctx, np.concatenate([x, np.zeros(
        st.plant.num_velocities())]))
    bl.GetInputPort("sequencer_command").FixValue(ctx, [2.0, 0.0, 0.0])
    bl.GetInputPort("behaviour").FixValue(ctx, [0.0])
    bl.GetInputPort("state").FixValue(ctx, [10.0])
    bl.GetInputPort("response_theta").FixValue(ctx, models.pahmm.theta[0, 10])
    skel = np.tile([1.0, -0.1, 1.2], 7)
    skel[15:18] = [0.75, -0.15, 1.05]
    skel[18:21] = [0.6, -0.12, 1.05]
    bl.GetInputPort("user_skeleton").FixValue(ctx, skel)
    scratch = ctx.Clone()
    step_us = per_call_us(lambda: bl._update(ctx, scratch.get_mutable_state()), n=30,
                          warmup=3)
    return {"ik_solve_ms": {"median": float(np.median(times)),
                            "p90": float(np.percentile(times, 90)),
                            "max": float(np.max(times))},
            "blender_step_us": float(step_us),
            "tracker_period_ms": 1e3 / 30.0}

