"""The tree file: a compiled interpretation tree as versioned JSON, and back into typed objects.

Layout (``schema: "binpick.tree/1"``)::

    part       {name, mesh_sha256, faces}
    sensor     tree.apparent.Sensor fields (the light rig in the camera frame, pixel, thresholds)
    noise      tree.observe.Noise fields
    settings   {samples, seed, min_margin, range_subdivisions, compiler, choice: the constants of
               the candidates and choices (vision.interpretation.CHOICE_SETTINGS)}
    groups     [{index, label: [face ids], members: [direction indices], representative, reason,
                 sectional_area_m2, class}]
    attitudes  [{group, direction, R_cam_obj, sectional_area_m2, model_normal, model_axis,
                 work_model: {L1..L6: the target's features, region<k>_{inertia, normal, axis,
                 plane_angle, shape, coverage, skew}: each region of the noise-free observation,
                 region<k>_{centre, surface}: its surface points' mean (object frame) and
                 surface characteristics, region<k>_{needles, class_centres, class_present}: its
                 normals and its surface classes' mean points (object frame; absent classes
                 zero), region<k>_{edge_directions, edge_counts, edges}: its
                 edge models (vision.edge_distribution.EdgeModels.to_arrays); read back by
                 vision.interpretation.WorkRegion},
                 observations, determination: {rules, choice (null, "A6", "brothers",
                 "brothers+A6", "A2+A6", "A5+A6": how to choose among the candidates,
                 tree.edge_rules),
                 model_regions, model_skew, half_turn_open, model_half_turn_edges, observations,
                 A6: {adopted, rate_fit, rate_check, a3_rate_fit, a3_rate_check, margin, reason},
                 brothers: {adopted, rate_fit, rate_check, with_edges}, A2 and A5: {adopted,
                 rate_fit, rate_check}, error_deg_median, error_deg_median_check, error_deg_p90,
                 error_deg_median_up_to_half_turn, half_turns, half_turn_settled}}]
    root       the classification node tree (tree.rules.Node): {kind, attitudes, rule, component,
               threshold, margin, children, reason}
    stats      {shape_groups, attitudes, classes, twins, depth, rules_adopted, ambiguous}

Floats are written with ``repr`` (bit-exact round trip); NaN margins as null.
"""

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from scenes.errors import InputError
from scenes.files import atomic_write_json
from tree.apparent import Sensor
from tree.rules import Node

SCHEMA = "binpick.tree/1"


@dataclass(frozen=True, eq=False)
class Attitude:
    """A representative attitude with its work model."""

    group: int
    direction: np.ndarray
    R_cam_obj: np.ndarray
    sectional_area: float
    model_normal: np.ndarray
    model_axis: np.ndarray
    work_model: dict
    observations: int
    determination: dict

    def to_dict(self):
        return {"group": self.group, "direction": self.direction.tolist(), "R_cam_obj": self.R_cam_obj.tolist(),
                "sectional_area_m2": self.sectional_area, "model_normal": self.model_normal.tolist(),
                "model_axis": self.model_axis.tolist(),
                "work_model": {k: np.asarray(v).tolist() for k, v in self.work_model.items()},
                "observations": self.observations, "determination": self.determination}

    @classmethod
    def from_dict(cls, d):
        return cls(int(d["group"]), np.array(d["direction"], dtype=np.float64), np.array(d["R_cam_obj"], dtype=np.float64),
                   float(d["sectional_area_m2"]), np.array(d["model_normal"], dtype=np.float64),
                   np.array(d["model_axis"], dtype=np.float64),
                   {k: np.array(v, dtype=np.float64) for k, v in d["work_model"].items()}, int(d["observations"]),
                   dict(d["determination"]))


@dataclass(frozen=True, eq=False)
class Tree:
    """A compiled interpretation tree (module docstring for the fields)."""

    part: dict
    sensor: Sensor
    noise: dict
    settings: dict
    groups: tuple
    attitudes: tuple
    root: Node
    stats: dict

    def attitude(self, group):
        """The :class:`Attitude` of shape group ``group``."""
        for a in self.attitudes:
            if a.group == group:
                return a
        raise InputError(f"group {group}: no representative attitude in this tree")

    def groups_seen(self, R_cam_obj, t_cam_obj, symmetries=None):
        """``set`` of int: the shape groups a part at ``R_cam_obj``, ``t_cam_obj`` (camera
        frame) shows the camera, one per rotation of ``symmetries`` ((K, 3, 3), the part's;
        default the identity alone): the group of the dome direction nearest the viewer
        direction (the camera's direction in the object frame)."""
        from tree.dome import dodecahedral_dome

        t = np.asarray(t_cam_obj, dtype=np.float64)
        d = np.asarray(R_cam_obj, dtype=np.float64).T @ (-t / np.linalg.norm(t))
        dome = dodecahedral_dome().centres  # the groups' members index its 60 directions
        group_of = {int(m): int(g["index"]) for g in self.groups for m in g["members"]}
        rotations = [np.eye(3)] if symmetries is None else np.asarray(symmetries, dtype=np.float64).reshape(-1, 3, 3)
        seen = (group_of.get(int(np.argmax(dome @ (S.T @ d)))) for S in rotations)
        return {g for g in seen if g is not None}

    def attitude_key(self, group):
        """What two shape groups share when they are one representative attitude: the group's
        class (symmetric twins are one class), or the group itself where it has none (nothing
        detectable)."""
        g = next((g for g in self.groups if g["index"] == group), None)
        if g is None:
            raise InputError(f"group {group}: not a shape group of this tree ({len(self.groups)} groups)")
        return ("class", int(g["class"])) if g.get("class") is not None else ("group", int(group))

    def check(self, part, sensor):
        """Refuse a tree compiled for another part or sensor, with a one-line error."""
        if part.mesh_hash != self.part.get("mesh_sha256"):
            raise InputError(f"tree: compiled for part {self.part.get('name')!r} "
                             f"(mesh {str(self.part.get('mesh_sha256'))[:12]}), "
                             f"not {part.name!r} (mesh {part.mesh_hash[:12]}); compile it for this part")
        mine, theirs = self.sensor.to_dict(), sensor.to_dict()
        if not all(np.allclose(np.asarray(mine[k]), np.asarray(theirs[k]), rtol=1e-9, atol=1e-12) for k in mine):
            diff = [k for k in mine if not np.allclose(np.asarray(mine[k]), np.asarray(theirs[k]), rtol=1e-9, atol=1e-12)]
            raise InputError(f"tree: compiled for another sensor ({', '.join(diff)} differ); compile it for this rig")

    def to_dict(self):
        return {"schema": SCHEMA, "part": self.part, "sensor": self.sensor.to_dict(), "noise": self.noise,
                "settings": self.settings, "groups": list(self.groups),
                "attitudes": [a.to_dict() for a in self.attitudes], "root": _node_to_dict(self.root),
                "stats": self.stats}

    @classmethod
    def from_dict(cls, d, *, where="tree"):
        if not isinstance(d, dict) or d.get("schema") != SCHEMA:
            got = d.get("schema") if isinstance(d, dict) else type(d).__name__
            raise InputError(f"{where}: schema {got!r}; expected {SCHEMA!r}")
        try:
            sensor = Sensor(**{k: (tuple(map(tuple, v)) if k == "light_dirs" else v) for k, v in d["sensor"].items()})
            root = _node_from_dict(d["root"])
            for node in root.nodes():
                children = {"split": (2,), "compare": (2,), "leaf": (0,), "ambiguous": (0,)}
                if len(node.children) not in children.get(node.kind, ()):
                    raise ValueError(f"node of kind {node.kind!r} with {len(node.children)} children")
                if node.kind == "compare" and node.rule not in ("L5", "L7"):
                    raise ValueError(f"compare node with rule {node.rule!r}, not L5 or L7")
            return cls(dict(d["part"]), sensor, dict(d["noise"]), dict(d["settings"]), tuple(d["groups"]),
                       tuple(Attitude.from_dict(a) for a in d["attitudes"]), root, dict(d["stats"]))
        except InputError as e:
            raise InputError(f"{where}: {e}") from None
        except (KeyError, TypeError, ValueError, AttributeError, IndexError) as e:
            raise InputError(f"{where}: malformed tree file ({type(e).__name__}: {e}); expected the {SCHEMA} "
                             "layout") from None


def _num(x):
    return None if x is None or (isinstance(x, float) and math.isnan(x)) else float(x)


def _node_to_dict(node):
    return {"kind": node.kind, "attitudes": list(node.attitudes), "rule": node.rule, "component": node.component,
            "threshold": _num(node.threshold), "margin": _num(node.margin),
            "children": [_node_to_dict(c) for c in node.children], "reason": node.reason}


def _node_from_dict(d):
    def num(x):
        return float("nan") if x is None else float(x)

    return Node(d["kind"], tuple(int(a) for a in d["attitudes"]), d["rule"], int(d["component"]), num(d["threshold"]),
                num(d["margin"]), tuple(_node_from_dict(c) for c in d["children"]), d["reason"])


def save_tree(tree, path):
    """Write ``tree`` to ``path`` atomically (never half-written)."""
    atomic_write_json(Path(path), tree.to_dict())
    return Path(path)


def load_tree(path):
    """:class:`Tree` from a tree file, with one-line errors for a missing or malformed one."""
    p = Path(path)
    try:
        text = p.read_text()
    except FileNotFoundError:
        raise InputError(f"{p}: no such tree file; expected the output of binpick compile") from None
    except OSError as e:
        raise InputError(f"{p}: cannot read ({e.strerror})") from None
    except UnicodeDecodeError:
        raise InputError(f"{p}: not text; expected a {SCHEMA} tree file (JSON)") from None
    try:
        d = json.loads(text)
    except json.JSONDecodeError as e:
        raise InputError(f"{p}: not JSON (line {e.lineno}: {e.msg}); expected a {SCHEMA} tree file") from None
    return Tree.from_dict(d, where=str(p))
