#version 330 core
flat in vec4 id_color;
out vec4 frag_color;

void main()
{
    frag_color = vec4(id_color.rgb, 1.0);
}
