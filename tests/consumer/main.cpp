#include <iostream>

#include "adm/io/mesh_io.h"
#include "adm/mesh/mesh.h"
#include "adm/render/render.h"

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  adm::Mesh mesh = adm::io::read_mesh(argv[1]);
  mesh.validate();
  const adm::Vertex m = mesh.edge_split(*mesh.edges().begin());
  mesh.edge_weld(m);
  mesh.validate();
  // adm::render links OSMesa and libpng privately: the package config must find them.
  adm::render::TriangleMesh triangle;
  triangle.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  triangle.triangles = {{0, 1, 2}};
  adm::render::RenderOptions options;
  options.width = options.height = 16;
  const adm::render::Image image = adm::render::render(triangle, options);
  std::cout << mesh.n_vertices() << " vertices, " << mesh.n_faces() << " faces, rendered " << image.width << " x "
            << image.height << "\n";
  return 0;
}
