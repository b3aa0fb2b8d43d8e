"""Would a pydobot-family client pass our emulator's fault tests? (Not collected by pytest.)

The project uses a Dobot client only if it passes tests/arm/test_dobot.py. This script runs
the same situations against pydobot and pydobotplus, each call in a thread with a 3 s limit,
and prints what each library did. Install them outside the project's environment first:

    pip install --target /tmp/pyd_eval --no-deps pydobot==1.3.2 pydobotplus==0.1.2
    PYTHONPATH=$PWD python tests/arm/dobot_peers_check.py
"""
import sys, threading
sys.path.insert(0, "/tmp/pyd_eval")
from rapnet.arm.dobot_emulator import DobotEmulator
from rapnet.arm.kinematics import load_arm
ARM = load_arm()

def run(name, fn, limit=3.0):
    out = {}
    def target():
        try:
            out["r"] = fn()
        except BaseException as e:
            out["e"] = f"{type(e).__name__}: {str(e)[:90]}"
    t = threading.Thread(target=target, daemon=True); t.start(); t.join(limit)
    res = "HUNG (> %.0f s)" % limit if t.is_alive() else out.get("e", f"ok {out.get('r')!r}"[:100])
    print(f"  {name:<28} {res}")

for lib in ("pydobot", "pydobotplus"):
    print(lib)
    mod = __import__(lib)
    def make(emu):
        return mod.Dobot(port=emu.port)
    # 1. connect + reachable move with wait
    emu = DobotEmulator(ARM, time_scale=0.05)
    def f():
        d = make(emu); d.move_to(250, 0, -50, 0, wait=True); return (emu.joints.round(1).tolist(), emu.errors[:2], emu.running)
    run("connect+move(wait)", f); emu.close()
    # 2. unreachable target
    emu = DobotEmulator(ARM, time_scale=0.05)
    def f():
        d = make(emu); d.move_to(600, 0, 0, 0, wait=True); return emu.alarms
    run("unreachable move(wait)", f); emu.close()
    # 3. mute
    emu = DobotEmulator(ARM, time_scale=0.05)
    def f():
        d = make(emu); emu.mute = True; return (d.pose() if hasattr(d, "pose") else d.get_pose())
    run("arm stops answering: pose()", f); emu.close()
    # 4. short reply
    emu = DobotEmulator(ARM, time_scale=0.05)
    def f():
        d = make(emu); emu.garble(1, "short"); return (d.pose() if hasattr(d, "pose") else d.get_pose())
    run("short reply: pose()", f); emu.close()
    # 5. bad checksum
    emu = DobotEmulator(ARM, time_scale=0.05)
    def f():
        d = make(emu); emu.garble(1, "checksum"); return (d.pose() if hasattr(d, "pose") else d.get_pose())
    run("bad checksum: pose()", f); emu.close()
    # 6. vanish
    emu = DobotEmulator(ARM, time_scale=0.05)
    def f():
        d = make(emu); emu.vanish(); return (d.pose() if hasattr(d, "pose") else d.get_pose())
    run("port vanishes: pose()", f); emu.close()
