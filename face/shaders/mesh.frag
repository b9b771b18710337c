#version 330 core
// The colour was lit per vertex (mesh.vert); a fragment only takes the interpolated value.
in vec4 lit_color;
out vec4 frag_color;

void main()
{
    frag_color = lit_color;
}
