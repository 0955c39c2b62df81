"""The picture of Fig. 4 (`cdpr-drake diagram`): a built Drake diagram as
Graphviz text, drawn left to right in the order of the paper's figure.

Drake's own `GetGraphvizString` draws every port of every system, the log
sinks and each exported output port, so Fig. 4 comes out several page
widths wide with more sinks than blocks. `graphviz_dot` draws one box per
block (its name, and its class where that differs), one arrow per pair of
connected blocks labelled with the signals it carries, and, by default,
leaves out the log sinks (the VectorLogSinks and the Multiplexers that
feed only them) and the exported outputs.

The blocks are ranked in FIG4_ORDER, the signal path of the paper's
figure: camera, features, servo law, Adjoint, pose estimate, Jacobian,
tension correction, the sum, winches, plant, tension sensors. An arrow
that goes back in that order (the plant's pose to the camera, the
measured tensions to the TCA) is a feedback arrow: drawn, but given no say
in the ranking, so the picture stays in the paper's order. A block that is
not in the list (a fault block, the TDA, the rendered camera's systems)
sits just after the block it reads from.
"""

import html
import shutil
import subprocess
from pathlib import Path

from pydrake.systems.primitives import Demultiplexer, Multiplexer, VectorLogSink

from cdpr_drake.common.errors import ConfigError

# The blocks of the paper's Fig. 4 in its order, by the names the parts give
# them (cdpr_drake.assembly.parts), in two rows read left to right: the
# visual servo loop, then the tension management, the winches and the robot
# (the TDA's blocks where the TCA's are).
FIG4_ROWS = (
    (
        "Camera",
        "FeatureExtraction",
        "VisualServoLaw",
        "Adjoint",
        "PoseEstimator",
        "CableJacobian",
    ),
    (
        "Winches",
        "Winches_cable_length",
        "CablePlant",
        "TensionSensors",
        "TensionCorrection",
        "TensionDistribution",
        "TdaLengthCorrection",
        "VS+TCA",
        "VS+TDA",
    ),
)

# How far from its neighbour a block that is not in FIG4_ROWS is placed.
_AFTER = 0.5


def is_logger(system, readers: dict) -> bool:
    """A VectorLogSink, or a Multiplexer whose every reader is one."""
    if isinstance(system, VectorLogSink):
        return True
    if isinstance(system, Multiplexer):
        targets = readers.get(system, [])
        return bool(targets) and all(isinstance(t, VectorLogSink) for t in targets)
    return False


def _connections(diagram) -> list[tuple]:
    """(source system, output port name, target system, input port name) of
    every connection inside the diagram, in a fixed order."""
    edges = [
        (src, src.get_output_port(o).get_name(), dst, dst.get_input_port(i).get_name())
        for (dst, i), (src, o) in diagram.connection_map().items()
    ]
    index = {s: k for k, s in enumerate(diagram.GetSystems())}
    return sorted(edges, key=lambda e: (index[e[0]], e[1], index[e[2]], e[3]))


def _without_demultiplexers(systems, edges):
    """The systems and connections with each Demultiplexer that reads one
    port drawn as the arrows it is: source → each reader, labelled with the
    reader's input."""
    demuxes = {s for s in systems if isinstance(s, Demultiplexer)}
    sources = {}
    for e in edges:
        if e[2] in demuxes:
            sources.setdefault(e[2], []).append(e)
    through = {d for d in demuxes if len(sources.get(d, [])) == 1}
    kept = []
    for e in edges:
        if e[2] in through:
            continue
        if e[0] in through:
            src, out, _, _ = sources[e[0]][0]
            e = (src, e[3], e[2], e[3])
        kept.append(e)
    return [s for s in systems if s not in through], kept


def _places(systems, edges, rows) -> dict:
    """(row, column) of each system: its place in `rows` among the blocks
    present; a block not in them goes just before the first placed block
    it feeds (a fault block before the block it corrupts, the rendered
    camera's systems before FeatureExtraction), else just after the last
    placed block it reads, else at the end of the last row."""
    names = {s.get_name() for s in systems}
    place = {}
    for r, row in enumerate(rows):
        present = [n for n in row if n in names]
        known = {n: (r, float(c)) for c, n in enumerate(present)}
        place.update({s: known[s.get_name()] for s in systems if s.get_name() in known})
    # Before what a block feeds first, so that a chain of them settles
    # behind the placed block it ends in; then after what it reads.
    for toward_readers in (True, False):
        while True:
            placed = len(place)
            for s in systems:
                if s in place:
                    continue
                if toward_readers:
                    near = [place[e[2]] for e in edges if e[0] is s and e[2] in place]
                    if near:
                        row, col = min(near)
                        place[s] = (row, col - _AFTER)
                else:
                    near = [place[e[0]] for e in edges if e[2] is s and e[0] in place]
                    if near:
                        row, col = max(near)
                        place[s] = (row, col + _AFTER)
            if len(place) == placed:
                break
    end = (len(rows) - 1, float(len(rows[-1])))
    return {s: place.get(s, end) for s in systems}


# The arrows' labels: the paper's symbols for the signals of Fig. 4, by
# output port name (any other port is labelled with its name).
SYMBOLS = {
    "X_WP": "X_WP",
    "corners_px": "corners",
    "rgb_image": "image",
    "features": "s",
    "depth": "Z",
    "theta_u_CdC": "θu",
    "visible": "visible",
    "features_ibvs": "corners (x, y)",
    "corner_depths": "corner depths",
    "features_pbvs": "[p_CdC; θu]",
    "V_C_C": "V_C",
    "V_P_P": "V_P",
    "X_WP_hat": "X̂_WP",
    "cable_velocity": "dl/dt",
    "cable_velocity_correction": "δ dl/dt",
    "sum": "dl/dt + δ dl/dt",
    "cable_length": "l",
    "tension": "τ",
    "tension_sensed": "τ",
    "tension_measured": "τ_m",
    "tension_desired": "τ_d",
}

# A block name longer than this is set on two lines, split between words.
_WRAP = 11


def _wrapped(name: str) -> str:
    """`name` in two lines at its most central word boundary (CamelCase or
    after an underscore) when longer than _WRAP characters
    ("Feature<BR/>Extraction")."""
    cuts = [
        k
        for k in range(1, len(name))
        if (name[k].isupper() and name[k - 1].islower()) or name[k - 1] == "_"
    ]
    if len(name) <= _WRAP or not cuts:
        return html.escape(name)
    k = min(cuts, key=lambda c: abs(2 * c - len(name)))
    return html.escape(name[:k]) + "<BR/>" + html.escape(name[k:])


def _label(system) -> str:
    name = _wrapped(system.get_name())
    kind = type(system).__name__
    if kind == system.get_name():
        return f"<<B>{name}</B>>"
    return f'<<B>{name}</B><BR/><FONT POINT-SIZE="10">{html.escape(kind)}</FONT>>'


def graphviz_dot(diagram, with_loggers: bool = False, rows=FIG4_ROWS) -> str:
    """The Graphviz text of `diagram`'s blocks (module docstring): each row
    of `rows` left to right, one under the other; with_loggers adds the log
    sinks, the monitors that feed only them and the exported output ports."""
    systems = list(diagram.GetSystems())
    edges = _connections(diagram)
    readers = {}
    for src, _, dst, _ in edges:
        readers.setdefault(src, []).append(dst)
    loggers = [s for s in systems if is_logger(s, readers)]
    # A monitor (the RoomMonitor) is not in Fig. 4 and feeds only the logs:
    # it is drawn with them.
    in_rows = {n for row in rows for n in row}
    loggers += [
        s
        for s in systems
        if s not in loggers
        and s.get_name() not in in_rows
        and any(dst is s for _, _, dst, _ in edges)
        and all(r in loggers for r in readers.get(s, []))
    ]
    blocks = [s for s in systems if s not in loggers]
    block_edges = [e for e in edges if e[0] in blocks and e[2] in blocks]
    blocks, block_edges = _without_demultiplexers(blocks, block_edges)
    place = _places(blocks, block_edges, rows)
    all_edges, systems, edges = edges, blocks, block_edges
    if with_loggers:
        # Columns of their own right of the blocks, with unlabelled arrows
        # that have no say in the blocks' places.
        last = max(col for _, col in place.values())
        place.update({s: (len(rows), last + 1 + k) for k, s in enumerate(loggers)})
        systems = blocks + loggers
        edges = block_edges + [
            e for e in all_edges if e[2] in loggers and e[0] in place
        ]
    systems.sort(key=lambda s: place[s])
    ids = {s: f"n{k}" for k, s in enumerate(systems)}
    lines = [
        f'digraph "{diagram.get_name()}" {{',
        "  rankdir=LR;",
        "  newrank=true;",
        "  nodesep=0.3;",
        "  ranksep=0.2;",
        '  node [shape=box, style="rounded", fontname="Helvetica", fontsize=16,'
        ' margin="0.08,0.04"];',
        '  edge [fontname="Helvetica", fontsize=13, color="#444444"];',
    ]
    for s in systems:
        # One group a row: Graphviz keeps a group's arrows straight.
        # The tooltip keeps the block's whole name where the label wraps it.
        tooltip = s.get_name().replace("\\", "\\\\").replace('"', '\\"')
        lines.append(
            f'  {ids[s]} [label={_label(s)}, tooltip="{tooltip}", '
            f"group=row{place[s][0]}];"
        )
    # A column of the picture is a rank; its rows top to bottom.
    columns = {}
    for s in systems:
        columns.setdefault(place[s][1], []).append(s)
    for col in sorted(columns):
        members = columns[col]
        lines.append("  { rank=same; " + " ".join(ids[s] for s in members) + "; }")
        for upper, lower in zip(members, members[1:], strict=False):
            lines.append(f"  {ids[upper]} -> {ids[lower]} [style=invis];")
    # One arrow per pair of blocks, labelled with the signals it carries.
    pairs = {}
    for src, out, dst, _ in edges:
        names = pairs.setdefault((src, dst), [])
        signal = SYMBOLS.get(out, out)
        if signal not in names:
            names.append(signal)
    for (src, dst), names in pairs.items():
        if dst in loggers:
            lines.append(
                f"  {ids[src]} -> {ids[dst]} [constraint=false, "
                'color="#999999", style=dotted, arrowsize=0.6];'
            )
            continue
        label = "<BR/>".join(html.escape(n) for n in names)
        attributes = [f"label=<{label}>"]
        (row_src, _), (row_dst, _) = place[src], place[dst]
        if place[src] >= place[dst] or row_src != row_dst:
            # Feedback or a change of row: drawn, but not allowed to
            # reorder the blocks; it leaves and enters a box on the side
            # that faces the other row (a feedback in a row: from below).
            attributes.append("constraint=false")
            tail, head = ("n", "s") if row_src > row_dst else ("s", "n")
            if row_src == row_dst:
                tail, head = "s", "s"
            attributes += [f"tailport={tail}", f"headport={head}"]
        if place[src] >= place[dst]:
            attributes += ['color="#1f77b4"', "style=dashed"]
        lines.append(f"  {ids[src]} -> {ids[dst]} [{', '.join(attributes)}];")
    if with_loggers and diagram.num_output_ports() > 0:
        lines.append(_outputs_node(diagram, ids))
        if loggers:
            lines.append(f"  {{ rank=same; {ids[loggers[-1]]}; outputs; }}")
    if with_loggers and loggers:
        # Right of every block: an invisible arrow from the last one.
        last = max(blocks, key=lambda s: place[s][1])
        lines.append(f"  {ids[last]} -> {ids[loggers[0]]} [style=invis];")
        for a, b in zip(loggers, loggers[1:], strict=False):
            lines.append(f"  {ids[a]} -> {ids[b]} [style=invis];")
    lines.append("}")
    return "\n".join(lines) + "\n"


def _outputs_node(diagram, ids) -> str:
    """The exported output ports as one box, with an arrow from each block
    that exports one."""
    names = [
        diagram.get_output_port(k).get_name() for k in range(diagram.num_output_ports())
    ]
    cells = "".join(f"<TR><TD>{html.escape(n)}</TD></TR>" for n in names)
    lines = [
        '  outputs [shape=plaintext, label=<<TABLE BORDER="1" CELLBORDER="0">'
        f"<TR><TD><B>output ports</B></TD></TR>{cells}</TABLE>>];"
    ]
    sources = []
    for k in range(diagram.num_output_ports()):
        port = diagram.get_output_port(k)
        system, _ = diagram.get_output_port_locator(port.get_index())
        if system in ids and system not in sources:
            sources.append(system)
    for system in sources:
        lines.append(
            f"  {ids[system]} -> outputs "
            '[constraint=false, color="#2ca02c", style=dotted, arrowsize=0.6];'
        )
    return "\n".join(lines)


def write_diagram(diagram, out, with_loggers: bool = False) -> Path:
    """Writes the picture of `diagram` to `out`: Graphviz text for .dot, else
    the format of its suffix (.svg, .png, .pdf) rendered by Graphviz's `dot`,
    which must be installed (ConfigError if not). Returns the path."""
    out = Path(out)
    dot = graphviz_dot(diagram, with_loggers)
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix == ".dot":
        out.write_text(dot)
        return out
    if shutil.which("dot") is None:
        raise ConfigError(
            f"--out {out}: rendering {out.suffix} needs Graphviz's `dot` "
            "(apt-get install graphviz); use a .dot file instead"
        )
    fmt = out.suffix.lstrip(".") or "svg"
    subprocess.run(["dot", f"-T{fmt}", "-o", str(out)], input=dot.encode(), check=True)
    return out
