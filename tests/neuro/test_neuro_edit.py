"""Editing the network from Python and in files: weights, biases, new and removed synapses,
the diff against the paper, TOML round trips, line-precise errors, and edits doing what the
theory of each module says."""

import math
import re
import tomllib

import numpy as np
import pytest

import neuro
from neuro import analysis, teaching


def random_inputs(n, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        x = rng.uniform(-1, 1, 5)
        x[2:] = rng.random(3) > 0.7
        yield x


def same_outputs(a, b, n=400):
    return all(np.array_equal(a.step(x), b.step(x)) for x in random_inputs(n))


def test_weights_biases_and_extra_synapses_edit_the_stepping_network_and_its_diff():
    """Controller(weights=, biases=, extra_synapses=) changes the compiled network that steps, tags
    the synapses as the user's, lists each change in diff() and counts them in its name."""
    ctrl = neuro.Controller(
        weights={("H1", "H1"): 4.0, ("H2", "H1"): -2.0},
        biases={"H3": 1.5},
        extra_synapses=[("I1", "M2", 0.3)],
    )
    assert ctrl.weight("H1", "H1") == 4.0 and ctrl.weight("I1", "M2") == 0.3
    assert ctrl.bias("H3") == 1.5
    assert ctrl.diff(neuro.Controller()) == [
        ("H1", "H1", 5.4, 4.0),
        ("H2", "H1", -3.55, -2.0),
        ("I1", "M2", None, 0.3),
        ("bias", "H3", 2.0, 1.5),
    ]
    assert neuro.Controller().diff(ctrl)[2] == ("I1", "M2", 0.3, None)
    tags = {(s.source, s.target): s.origin for s in ctrl.synapses}
    assert tags[("H1", "H1")] == "user" and tags[("I1", "M2")] == "user"
    assert tags[("I1", "H1")] == "S" and tags[("H1", "H3")] == "R"
    assert ctrl.name == "network, 4 edits"
    # The edit is in the compiled network that steps.
    idx = ctrl.network.index
    assert ctrl.network.weights[idx["H1"], idx["H1"]] == 4.0
    assert ctrl.network.weights[idx["M2"], idx["I1"]] == 0.3
    assert ctrl.network.bias[idx["H3"]] == 1.5


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"weights": {("H1", "H99"): 1.0}}, ["H99", "nearest", "H9"]),
        ({"weights": {("H1", "H4"): 1.0}}, ["no synapse H1 -> H4", "H3 -> H4", "extra_synapses"]),
        ({"weights": {("H1", "H1"): math.nan}}, ["H1 -> H1", "finite"]),
        ({"weights": {("H1", "H1"): math.inf}}, ["finite"]),
        ({"weights": {("H1", "H1"): "strong"}}, ["number"]),
        ({"biases": {"H3x": 1.0}}, ["H3x", "nearest", "H3"]),
        ({"biases": {"I1": 1.0}}, ["input"]),
        ({"biases": {"H3": -math.inf}}, ["finite"]),
        ({"extra_synapses": [("H1", "H1", 1.0)]}, ["exists already", "weights="]),
        ({"extra_synapses": [("H1", "I2", 1.0)]}, ["input cannot be a target"]),
        ({"extra_synapses": [("H1", "M2")]}, ["(source, target, weight)"]),
        ({"without": {"CPG"}, "weights": {("H11", "H11"): 1.0}}, ["H11", "no neuron"]),
    ],
)
def test_bad_edits_name_the_culprit_and_the_nearest_names(kwargs, words):
    with pytest.raises(ValueError) as err:
        neuro.Controller(**kwargs)
    text = str(err.value)
    assert "\n" not in text
    for word in words:
        assert word in text, text


def test_a_failed_edit_changes_nothing():
    ctrl = neuro.Controller()
    with pytest.raises(ValueError):
        ctrl.edit(weights={("H1", "H1"): 1.0, ("H1", "H99"): 2.0})
    assert ctrl.weight("H1", "H1") == 5.4 and ctrl.diff(neuro.Controller()) == []


def test_a_live_edit_keeps_the_state_and_applies_at_the_next_step():
    a, b = neuro.Controller(), neuro.Controller()
    for x in random_inputs(100):
        a.step(x)
        b.step(x)
    before = a.output.copy()
    a.edit(weights={("H11", "H11"): 1.2})
    assert np.array_equal(a.output, before)  # nothing jumps
    x = [-1, -1, 1, 0, 0]
    assert not np.array_equal(a.step(x), b.step(x)) or a.activity["H11"] != b.activity["H11"]
    a.edit(remove_synapses=[("I1", "H1")])
    with pytest.raises(ValueError, match="no synapse I1 -> H1"):
        a.weight("I1", "H1")
    assert ("I1", "H1", 7.0, None) in a.diff(neuro.Controller())


@pytest.mark.parametrize(
    "make",
    [
        lambda: neuro.Controller(),
        lambda: neuro.Controller(mrc_memory=False),
        lambda: neuro.Controller(without={"VRN", "PSN"}, optional_synapses=True),
        lambda: neuro.Controller(
            weights={("H1", "H1"): 4.0}, biases={"M7": -1.0}, extra_synapses=[("I3", "M4", 0.2)]
        ),
    ],
)
def test_files_round_trip_exactly(make, tmp_path):
    ctrl = make()
    path = tmp_path / "net.toml"
    neuro.save(ctrl, path)
    back = neuro.load(path)
    assert back.diff(ctrl) == [] and ctrl.diff(back) == []
    assert back.neurons == ctrl.neurons and back.name == ctrl.name
    assert back.without == ctrl.without and back.kind == ctrl.kind
    assert [s.origin for s in back.synapses] == [s.origin for s in ctrl.synapses]
    assert same_outputs(make(), back)
    text = path.read_text()
    assert text.startswith("# ") and 'tag = "S"' in text


def test_a_file_edited_by_hand_loads_with_its_changes(tmp_path):
    path = tmp_path / "net.toml"
    neuro.save(neuro.Controller(), path)
    text = path.read_text().replace(
        '{ source = "H1", target = "H1", weight = 5.4, tag = "S"',
        '{ source = "H1", target = "H1", weight = 3.0, tag = "user"',
    )
    added = '  { source = "I2", target = "M2", weight = 0.5 },\n'
    text = text.replace("synapses = [\n", "synapses = [\n" + added)
    path.write_text(text)
    ctrl = neuro.load(path)
    assert ctrl.weight("H1", "H1") == 3.0 and ctrl.weight("I2", "M2") == 0.5
    assert {(s, t) for s, t, *_ in ctrl.diff(neuro.Controller())} == {("H1", "H1"), ("I2", "M2")}


def broken(tmp_path, old, new, count=1):
    path = tmp_path / "net.toml"
    neuro.save(neuro.Controller(), path)
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, count))
    return path


SYN = 'target = "H2", weight = 7.0'


@pytest.mark.parametrize(
    "old, new, words, line_has",
    [
        (SYN, 'target = "H99", weight = 7.0', ["no neuron 'H99'"], "H99"),
        (SYN, 'target = "I3", weight = 7.0', ["input cannot be"], '"I3"'),
        (SYN, 'target = "H2", weight = "x"', ["must be a number"], '"x"'),
        (SYN, 'target = "H2", weight = nan', ["finite"], "nan"),
        (SYN, 'target = "H2", weight = 7.0, colour = 1', ["unknown field"], "colour"),
        (SYN + ', tag = "S"', SYN + ', tag = "X"', ["tag"], '"X"'),
        ('source = "I2", target = "H2"', 'source = "I1", target = "H1"', ["twice"], "I1"),
        ('H3 = { module = "glue"', 'H3 = { module = "glue", x = 1', ["H3", "unknown"], "H3 ="),
        ('transfer = "linear"', 'transfer = "relu"', ["transfer"], "relu"),
        ("format = 1", "format = 2", ["newer", "upgrade"], "format = 2"),
        ("format = 1", "", ["not a network file"], None),
        (SYN, 'target = "H2" weight = 7.0', ["not valid TOML"], '"H2" weight'),
        ("M7 = {", "M77 = {", ["no neuron 'M7'", "M77"], 'target = "M7"'),
    ],
)
def test_bad_files_get_one_line_naming_file_and_line(tmp_path, old, new, words, line_has):
    path = broken(tmp_path, old, new)
    with pytest.raises(ValueError) as err:
        neuro.load(path)
    message = str(err.value)
    assert "\n" not in message
    assert message.startswith(f"{path}:"), message
    for word in words:
        assert word in message, message
    if line_has is not None:
        found = re.match(rf"{re.escape(str(path))}:(\d+): ", message)
        # Our own checks always name the line; a TOML syntax error, where tomllib tells it.
        assert found or "not valid TOML" in message, message
        if found:
            line = int(found.group(1))
            assert line_has in path.read_text().splitlines()[line - 1], message


def test_a_toml_syntax_error_takes_its_line_from_the_parser_s_lineno(monkeypatch):
    def refuse(_text):
        error = tomllib.TOMLDecodeError("Expected something (at line 99, column 1)")
        error.lineno, error.msg = 7, "Expected something"  # as tomllib gives them since 3.14
        raise error

    monkeypatch.setattr(neuro.files.tomllib, "loads", refuse)
    with pytest.raises(ValueError, match=r"^net\.toml:7: not valid TOML \(Expected something\)$"):
        neuro.files.loads("x", "net.toml")


def test_a_file_nested_deeper_than_we_read_is_refused_in_our_words_with_its_line():
    deep = "format = 1\n" + "a = " + "[" * (neuro.files.MAX_NESTING + 1)
    with pytest.raises(ValueError, match=r"^net\.toml:2: not valid TOML \(nested too deeply"):
        neuro.files.loads(deep, "net.toml")
    # Brackets in strings and comments do not count; a file just within the limit is read.
    fine = 'note = "' + "[" * 500 + '" # ' + "{" * 500 + "\n" + "a = " + "[" * 100 + "]" * 100
    with pytest.raises(ValueError, match="not a network file"):  # parsed, then ours to refuse
        neuro.files.loads(fine, "net.toml")


def test_empty_binary_foreign_big_or_missing_files_are_refused_by_name(tmp_path):
    """Files that are not network files (empty, binary, another tool's TOML, over 1 MB) are refused
    naming the file; a missing one as unreadable."""
    for name, data in {
        "empty.toml": b"",
        "binary.toml": bytes(range(256)),
        "other.toml": b'[tool.poetry]\nname = "x"\n',
        "big.toml": b"# " + b"x" * 1_100_000,
    }.items():
        (tmp_path / name).write_bytes(data)
        with pytest.raises(ValueError, match=name):
            neuro.load(tmp_path / name)
    with pytest.raises(ValueError, match="cannot read"):
        neuro.load(tmp_path / "missing.toml")


def cpg_frequency(ctrl, n=1500):
    h11 = []
    for _ in range(n):
        ctrl.step([-1, -1, 1, 0, 0])
        h11.append(ctrl.activity["H11"])
    return analysis.frequency(np.array(h11[300:]), neuro.CONTROL_HZ)


def test_the_cpg_frequency_follows_its_rotation_angle():
    base = cpg_frequency(neuro.Controller())
    assert base == pytest.approx(0.785, abs=0.01)
    freqs = {
        s: cpg_frequency(neuro.Controller(weights=teaching.cpg_weights(s))) for s in (1.5, 2.0)
    }
    assert base < freqs[1.5] < freqs[2.0]
    # Well above the tanh's damping the SO(2) rotation sets the frequency: angle / 2 pi per update.
    angle = math.atan2(0.4, 1.5) * 2.0
    assert freqs[2.0] == pytest.approx(angle / (2 * math.pi) * neuro.CONTROL_HZ, rel=0.05)
    # Below a gain of 1 the oscillation dies out.
    dead = neuro.Controller(weights=teaching.cpg_weights(gain_scale=0.6))
    h11 = []
    for _ in range(300):
        dead.step([-1, -1, 1, 0, 0])
        h11.append(dead.activity["H11"])
    assert analysis.amplitude(np.array(h11[200:])) < 1e-3


def test_mrc_switching_levels_come_from_the_current_weights():
    on, off = analysis.mrc_switch_levels(neuro.Controller())
    assert on == pytest.approx(-0.02, abs=0.01) and off == pytest.approx(-0.99, abs=0.01)
    # Without self and cross connections there is no hysteresis: H1 = tanh(7 I1).
    on, off = analysis.mrc_switch_levels(neuro.Controller(mrc_memory=False))
    assert abs(on - off) < 0.005 and abs(on) < 0.005
    ctrl = neuro.Controller(**neuro.TEACHING["MRC without self-connections"])
    on, off = analysis.mrc_switch_levels(ctrl)
    assert abs(on - off) < 0.01
    # Weaker self-excitation narrows the loop; the levels agree with a slow sweep.
    ctrl = neuro.Controller(weights={("H1", "H1"): 3.0})
    on, off = analysis.mrc_switch_levels(ctrl)
    assert off < on and 0.3 < on - off < 0.99
    levels = np.concatenate([np.linspace(-1, 1, 2000), np.linspace(1, -1, 2000)])
    h1 = []
    for level in levels:
        ctrl.step([level, -1, 0, 0, 0])
        h1.append(ctrl.activity["H1"])
    swept_on, swept_off = analysis.switch_levels(levels, np.array(h1))
    assert swept_on == pytest.approx(on, abs=0.02) and swept_off == pytest.approx(off, abs=0.02)


def test_every_teaching_preset_is_a_valid_edit_and_changes_something():
    for name, edit in neuro.TEACHING.items():
        ctrl = neuro.Controller(**edit)
        assert ctrl.diff(neuro.Controller()), name
        assert not same_outputs(ctrl, neuro.Controller(), 300), name


# -- bounded reading ----------------------------------------------------------------------------


def with_neurons(count: int, inline: bool = False) -> str:
    """The paper's network file with ``count`` extra neurons (each its own line, or all of them
    in one inline table, which the line-counting of a pre-check cannot see)."""
    text = neuro.files.dumps(neuro.Controller())
    extra = [f"X{i} = {{ bias = 0.1 }}" for i in range(count)]
    if not inline:
        return text + "\n".join(extra) + "\n"
    head, table = text.split("[neurons]\n")
    rows = [line for line in table.splitlines() if line.strip()]
    return head + "neurons = { " + ", ".join(rows + extra) + " }\n"


def with_synapses(count: int, key: str = "source") -> str:
    """The paper's network file with ``count`` extra synapses between its neurons, their
    ``source`` key spelled ``key`` (TOML reads ``"\\u0073ource"`` as ``source``)."""
    paper = neuro.Controller()
    have = {(s.source, s.target) for s in paper.synapses}
    targets = [n.name for n in paper.neuron_table]
    pairs = [(s, t) for s in paper.neurons for t in targets if (s, t) not in have][:count]
    assert len(pairs) == count
    added = "".join(f'  {{ {key} = "{s}", target = "{t}", weight = 0.01 }},\n' for s, t in pairs)
    return neuro.files.dumps(paper).replace("synapses = [\n", "synapses = [\n" + added)


def test_the_paper_s_network_is_within_every_bound():
    ctrl = neuro.Controller(optional_synapses=True)
    assert len(ctrl.neuron_table) <= neuro.files.MAX_NEURONS
    assert len(ctrl.synapses) <= neuro.files.MAX_SYNAPSES
    lo, hi = neuro.files.VALUE_RANGE
    assert all(lo <= s.weight <= hi for s in ctrl.synapses)
    assert all(lo <= n.bias <= hi for n in ctrl.neuron_table)
    largest = neuro.files.MAX_NEURONS - len(neuro.Controller().neuron_table)
    assert len(neuro.files.loads(with_neurons(largest)).neuron_table) == neuro.files.MAX_NEURONS


@pytest.mark.parametrize("inline", [False, True], ids=["lines", "one-inline-table"])
def test_more_neurons_than_the_bound_are_refused_in_one_line(inline):
    over = neuro.files.MAX_NEURONS - len(neuro.Controller().neuron_table) + 1
    with pytest.raises(ValueError, match="net.toml") as err:
        neuro.files.loads(with_neurons(over, inline), "net.toml")
    message = str(err.value)
    assert "\n" not in message and f"at most {neuro.files.MAX_NEURONS} neurons" in message


def test_a_neuron_bomb_is_refused_before_any_matrix_is_built(monkeypatch):
    """60,000 neurons in one inline table (under the byte limit): refused by count, so the
    dense weight matrix (26.9 GiB for that many) is never allocated."""
    names = [*neuro.MOTORS, *(f"X{i}" for i in range(60_000))]
    neurons = ", ".join(f"{name} = {{}}" for name in names)
    text = f"format = 1\nsynapses = []\nneurons = {{ {neurons} }}\n"
    assert len(text.encode()) <= neuro.files.MAX_BYTES
    built = []
    monkeypatch.setattr(neuro.network.Network, "__init__", lambda *a, **k: built.append(a))
    with pytest.raises(ValueError, match="at most"):
        neuro.files.loads(text, "bomb.toml")
    assert built == []


@pytest.mark.parametrize("key", ["source", '"\\u0073ource"'])
def test_more_synapses_than_the_bound_are_refused_however_the_keys_are_spelled(key):
    over = neuro.files.MAX_SYNAPSES - len(neuro.Controller().synapses) + 1
    text = with_synapses(over, key)
    assert key != "source" or text.count("source") > neuro.files.MAX_SYNAPSES
    with pytest.raises(ValueError, match=f"at most {neuro.files.MAX_SYNAPSES} synapses"):
        neuro.files.loads(text, "net.toml")
    fits = with_synapses(neuro.files.MAX_SYNAPSES - len(neuro.Controller().synapses), key)
    assert len(neuro.files.loads(fits).synapses) == neuro.files.MAX_SYNAPSES


@pytest.mark.parametrize(
    "old, new, what",
    [
        (SYN, 'target = "H2", weight = 1e308', "weight"),
        (SYN, 'target = "H2", weight = -20.5', "weight"),
        ('transfer = "tanh", bias = 0.0', 'transfer = "tanh", bias = 1e308', "bias"),
        ("initial = 0.001", "initial = 1e5", "initial"),
    ],
)
def test_numbers_beyond_the_page_s_range_are_refused_in_one_line(tmp_path, old, new, what):
    path = broken(tmp_path, old, new)
    with pytest.raises(ValueError) as err:
        neuro.load(path)
    message = str(err.value)
    lo, hi = neuro.files.VALUE_RANGE
    assert "\n" not in message and what in message and f"{lo:g}..{hi:g}" in message, message


def test_reading_a_file_visits_each_line_a_bounded_number_of_times(monkeypatch):
    """Finding the line of every neuron and synapse walks the file once, not once per entry
    (which took 13 s for 4,000 neurons): the lines visited stay within a few times the file's."""
    visited = [0]

    class Lines(list):
        def __iter__(self):
            for line in super().__iter__():
                visited[0] += 1
                yield line

        def __getitem__(self, i):
            visited[0] += 1
            return super().__getitem__(i)

    init = neuro.files._Lines.__init__

    def counting(self, text, where):
        init(self, text, where)
        self.lines = Lines(self.lines)

    monkeypatch.setattr(neuro.files._Lines, "__init__", counting)
    text = with_synapses(neuro.files.MAX_SYNAPSES - len(neuro.Controller().synapses))
    neuro.files.loads(text)
    assert visited[0] <= 4 * len(text.splitlines()), visited[0]
