#version 330 core
// Instance-id pass: outputs the per-vertex colour (the instance id encoded in RGB) unlit.
layout(location = 0) in vec3 position;
layout(location = COLOR_0_LOC) in vec4 color_0;
layout(location = INST_M_LOC) in mat4 inst_m;

uniform mat4 P;
uniform mat4 V;
uniform mat4 M;

flat out vec4 id_color;

void main()
{
    gl_Position = P * V * M * inst_m * vec4(position, 1.0);
    id_color = color_0;
}
