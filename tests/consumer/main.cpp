#include <iostream>

#include "adm/io/mesh_io.h"
#include "adm/mesh/mesh.h"

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  adm::Mesh mesh = adm::io::read_mesh(argv[1]);
  mesh.validate();
  const adm::Vertex m = mesh.edge_split(*mesh.edges().begin());
  mesh.edge_weld(m);
  mesh.validate();
  std::cout << mesh.n_vertices() << " vertices, " << mesh.n_faces() << " faces\n";
  return 0;
}
