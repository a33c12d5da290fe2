"""A workaround for MaterialX 1.39.5's ESSL generator with geompropvalue: the vertex stage
declares the vertex attribute and the varying under the same name (`in vec4 i_geomprop_X;`
and `out vec4 i_geomprop_X;`, GLSL keeps the varying in a block, ESSL has none), which no
ESSL compiler accepts. Renaming the varying to `v_geomprop_X` in both stages fixes it; the
attribute keeps its name (bind the primvar `X` to `i_geomprop_X`)."""
import re


def fix_geomprop_varyings(vertex, pixel):
    """(vertex, pixel) ESSL sources with every geomprop varying renamed (module docs)."""
    vertex = re.sub(r"\bout (\w+) i_geomprop_", r"out \1 v_geomprop_", vertex)
    vertex = re.sub(r"^(\s*)i_geomprop_(\w+) = i_geomprop_\2;", r"\1v_geomprop_\2 = i_geomprop_\2;",
                    vertex, flags=re.M)
    pixel = re.sub(r"\bi_geomprop_", "v_geomprop_", pixel)
    return vertex, pixel
