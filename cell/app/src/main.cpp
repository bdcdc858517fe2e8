#include <cstdio>
int main() { std::puts("cell: skeleton"); return 0; }
