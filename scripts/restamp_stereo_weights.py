"""Re-stamp the committed stereo weights for a dataset whose fit sessions did not change.

F's committed weights are used only when the run's fit frames have the data id they were
trained on. For simulated data that id is built from each fit session's generator config
hash, so a change of the simulator config that leaves the fit sessions' frames as they
were (another session's weather, say) still changes it. This checks that every file of
every fit session (``meta.json`` aside, whose ``config_hash`` is what changed) is byte
for byte the same in the dataset the weights were trained on and in the new one, that the
old folder gives the id in ``provenance.json``, and only then records the new id there,
with the old one and the reason under ``data_hash_history``. F's accuracy recorded beside
the weights (``metrics``) was measured on the old dataset's test sessions: it moves into
that history entry, and the next perceive stage records it anew. Provenance is written
only by code (this script, ``make stereo-weights`` and the perceive stage). Usage:

    .venv/bin/python scripts/restamp_stereo_weights.py OLD_DATASET NEW_DATASET \
        [--weights weights/stereo_net/default] --why "..."
"""

from __future__ import annotations

import argparse
import datetime
import hashlib
import json
import sys
from pathlib import Path

from ipr_exp.data.frame_stack import load_frames
from ipr_exp.data.sim_format import load_sequence
from ipr_exp.training.stereo_members import training_data_id


def _files_hash(session: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(session.rglob("*")):
        if p.is_file() and p.name != "meta.json":
            h.update(str(p.relative_to(session)).encode())
            h.update(p.read_bytes())
    return h.hexdigest()


def fit_id(root: Path, sessions: list[str], per_session: int) -> str:
    seqs = [load_sequence(root / s) for s in sessions]
    return training_data_id(load_frames(seqs, per_session, need_supervisory=False), seqs)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("--weights", type=Path, default=Path("weights/stereo_net/default"))
    ap.add_argument("--why", required=True)
    args = ap.parse_args()
    prov_path = args.weights / "provenance.json"
    prov = json.loads(prov_path.read_text())
    fit = list(prov["fit_sessions"])
    per = int(prov["config"]["schedule"]["train_frames_per_session"])
    old_id = fit_id(args.old, fit, per)
    if old_id != prov["data_hash"]:
        print(f"{args.old}: its fit frames have id {old_id}, not the weights' "
              f"{prov['data_hash']}: not the dataset they were trained on", file=sys.stderr)
        return 2
    for s in fit:
        if _files_hash(args.old / s) != _files_hash(args.new / s):
            print(f"{s}: its files differ between {args.old} and {args.new}: the weights "
                  "were not trained on the new frames; retrain them (make stereo-weights)",
                  file=sys.stderr)
            return 2
    new_id = fit_id(args.new, fit, per)
    entry = {"data_hash": old_id, "replaced_by": new_id, "why": args.why,
             "date": datetime.date.today().isoformat(),
             "check": "every file of the fit sessions but meta.json byte-identical"}
    if "metrics" in prov:
        entry["metrics"] = prov.pop("metrics")
        entry["metrics_note"] = "F's accuracy as measured on the old dataset"
    prov.setdefault("data_hash_history", []).append(entry)
    prov["data_hash"] = new_id
    prov_path.write_text(json.dumps(prov, indent=2, sort_keys=True))
    print(f"{prov_path}: data hash {old_id} -> {new_id} ({', '.join(fit)} byte-identical)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
