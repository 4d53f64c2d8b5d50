# A global 2D ESDF slice: minimum signed distance over the robot's vertical profile
# (0.475 m to 0.925 m in the paper's appendix). Frame: map (header.frame_id).

std_msgs/Header header
float64 resolution            # m per cell (square cells); float64 so both drivers index cells alike
float64 origin_x              # map-frame x of the lower-left corner of cell (row 0, col 0), m
float64 origin_y              # map-frame y of that corner, m
float32 z_min                 # vertical profile the slice was taken over, m
float32 z_max
uint32 width                  # number of columns (along x)
uint32 height                 # number of rows (along y)
float32[] data                # height*width, row-major: data[r*width + c] is the signed
                              # distance (m) at the centre of cell (r, c); negative inside
                              # obstacles; cells outside the mapped area hold -1.0
