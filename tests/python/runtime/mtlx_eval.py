"""A small interpreter over MaterialX node graphs, for the nodes the prtbake library uses
(geompropvalue, image, extract, combine3, multiply, add): evaluates a nodedef's output from
its inputs, geometric properties and image samples, independently of the library's generator.
MaterialX's Python package generates shader code but cannot run it; this checks the graph's
arithmetic."""
import numpy as np
import MaterialX as mx


def _value(inp):
    v = inp.getValue()
    if isinstance(v, (mx.Color3, mx.Vector2, mx.Vector3, mx.Vector4)):
        return np.array(list(v), dtype=np.float64)
    return v


def evaluate(graph, interface, geomprops, images):
    """The graph's `out`: `interface` maps nodedef input names to values, `geomprops` geomprop
    name -> array, `images` filename -> array (the sampled texel)."""
    cache = {}

    def inp_value(node, name):
        i = node.getInput(name)
        if i is None:
            raise KeyError(f"{node.getName()}: no input {name}")
        if i.getNodeName():
            return node_value(graph.getNode(i.getNodeName()))
        if i.getInterfaceName():
            return interface[i.getInterfaceName()]
        return _value(i)

    def node_value(node):
        name = node.getName()
        if name in cache:
            return cache[name]
        cat = node.getCategory()
        if cat == "geompropvalue":
            v = np.asarray(geomprops[inp_value(node, "geomprop")], dtype=np.float64)
        elif cat == "image":
            assert inp_value(node, "uaddressmode") == "clamp"
            v = np.asarray(images[inp_value(node, "file")], dtype=np.float64)
            if node.getType() == "float":
                v = float(np.atleast_1d(v)[0])
        elif cat == "extract":
            v = float(inp_value(node, "in")[inp_value(node, "index")])
        elif cat == "combine3":
            v = np.array([inp_value(node, f"in{k}") for k in (1, 2, 3)], dtype=np.float64)
        elif cat == "multiply":
            v = inp_value(node, "in1") * inp_value(node, "in2")
        elif cat == "add":
            v = inp_value(node, "in1") + inp_value(node, "in2")
        else:
            raise ValueError(f"node {name}: category {cat} not interpreted")
        cache[name] = v
        return v

    out = graph.getOutput("out")
    return node_value(graph.getNode(out.getNodeName()))
