"""docs/parameters.md is the nodes' own declarations: regenerated here, it must not differ."""

from salt_ros.ros import parameter_docs


def test_the_parameter_reference_is_what_the_nodes_declare(tmp_path):
    out = tmp_path / "parameters.md"
    parameter_docs.main(["--output", str(out)])
    assert out.read_text() == parameter_docs.DOC.read_text(), (
        "docs/parameters.md is out of date: python -m salt_ros.ros.parameter_docs"
    )


def test_the_reference_lists_every_node_executable():
    from test_entry_points import NODES

    assert set(parameter_docs.NODES) == NODES
    text = parameter_docs.DOC.read_text()
    for node in NODES:
        assert f"## {node}\n" in text
